"""The task table (see dexforce_core.bench.tasks). Last line: JSON."""

import json
import sys

from dexforce_core.bench.tasks import run

if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv)))
