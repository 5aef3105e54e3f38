"""Physics and impedance-control speed (see dexforce_core.bench.sim). Last line: JSON."""

import json
import sys

from dexforce_core.bench.sim import run

if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv)))
