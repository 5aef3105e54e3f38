"""Benchmark MCAP recordings: `python benchmarks/bench_recording.py [minutes]`.

Prints the results of `dexforce_core.bench.recording.run` as one JSON line, last.
"""

import json
import sys

from dexforce_core.bench.recording import run

if __name__ == "__main__":
    minutes = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
    print(json.dumps(run(minutes)))
