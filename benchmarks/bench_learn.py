"""Diffusion-policy training and inference speed (dexforce_core.bench.learn). Last line: JSON."""

import json
import sys

from dexforce_core.bench.learn import run

if __name__ == "__main__":
    threads = int(sys.argv[sys.argv.index("--threads") + 1]) if "--threads" in sys.argv else None
    print(json.dumps(run(quick="--quick" in sys.argv, num_threads=threads)))
