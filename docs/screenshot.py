"""Make docs/studio.png from the first-use journey (tests/ui/test_journey.py).

    MENAGERIE_ROOT=../shared/menagerie MUJOCO_GL=egl .venv/bin/python docs/screenshot.py

Runs the journey in Debian's chromium (software WebGL: a few minutes on two cores)
with its screenshots kept in a temp dir, and copies the Stage-2 step -- a replay beside
its demo at the hardest press -- to docs/studio.png.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "studio.png"
STEP = "stage2"


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "DEXFORCE_JOURNEY_DIR": tmp}
        test = str(ROOT / "tests" / "ui" / "test_journey.py")
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", test], env=env, cwd=ROOT)
        shots = sorted(Path(tmp).glob(f"*-{STEP}.png"))
        if not shots:
            print(f"the journey made no {STEP} screenshot (pytest exit {done.returncode})")
            return 1
        shutil.copyfile(shots[0], OUT)
    print(f"wrote {OUT}")
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
