"""Make docs/studio.png: the studio page with a Stage-2 replay beside its demo.

    MENAGERIE_ROOT=../shared/menagerie MUJOCO_GL=egl .venv/bin/python docs/screenshot.py

Collects a scripted slide_cube demo, replays it with wrist images (Stage 2), opens the
studio on both at the moment the finger presses hardest, and photographs the page with
Debian's chromium (software WebGL: the first frame takes ~30 s).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "studio.png"
CHROMIUM = "/usr/bin/chromium"
VIEWPORT = {"width": 1440, "height": 900}


def make_data(root: Path) -> tuple[str, str]:
    from dexforce_core.pipeline import kinesthetic_demo, replay, write_episode
    from dexforce_core.tasks import TaskEnv

    env = TaskEnv("slide_cube")
    demo = root / "slide_cube" / "kin-s000-demo.mcap"
    demo.parent.mkdir(parents=True)
    write_episode(kinesthetic_demo(env, 0), env, demo, stage="kinesthetic", seed=0)
    result = replay(demo, root, images=True)
    return "slide_cube", Path(result["recording"]).stem


def main() -> int:
    from playwright.sync_api import sync_playwright

    from studio_ui.app import standalone_studio

    with tempfile.TemporaryDirectory() as tmp:
        task, rep = make_data(Path(tmp))
        with standalone_studio(Path(tmp)) as studio, sync_playwright() as p:
            server = studio.server
            pb = studio.load_recording(task, rep)
            f = np.linalg.norm(pb.companion.arrays["f"][:, 0], axis=-1)
            studio.request_seek(float(pb.companion.t[int(np.argmax(f))]))
            browser = p.chromium.launch(
                executable_path=CHROMIUM, headless=True,
                args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
            )  # fmt: skip
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(f"http://127.0.0.1:{server.get_port()}")
            page.wait_for_selector("canvas", timeout=60_000)
            time.sleep(3)
            page.screenshot(timeout=120_000)  # the slow first frame (shaders)
            close = page.locator("button.mantine-Notification-closeButton")
            if close.count():
                close.first.click()
            time.sleep(2)
            page.screenshot(path=str(OUT), timeout=120_000)
            browser.close()
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
