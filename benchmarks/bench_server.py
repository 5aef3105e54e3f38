"""REST latency (p50/p99) of list, frames and targets, idle and while Stage-2 replays run.

A real `dexforce serve` process on 127.0.0.1 over a temp data dir holding one synthetic
5-minute 30 Hz 4-finger recording (the scrubbing case) and one scripted slide_cube demo
that replay jobs replay back to back during the loaded phase. Requests come from this
process over HTTP (keep-alive). Last line: JSON.

    python benchmarks/bench_server.py [--n 200]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

from dexforce_core.pipeline import collect
from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter

FINGERS = ("ff", "mf", "rf", "th")
SERVE = (
    "import sys; from dexforce_core.cli import main; from server.cli import register; "
    "sys.exit(main(sys.argv[1:], extra=[register]))"
)


def synthetic_recording(path: Path, seconds: float = 300.0, rate: float = 30.0) -> None:
    meta = RecordingMeta(task="bench", seed=0, stage="kinesthetic", fingers=FINGERS)
    rng = np.random.default_rng(0)
    path.parent.mkdir(parents=True, exist_ok=True)
    with RecordingWriter(path, meta, joint_names=[f"j{i}" for i in range(16)]) as w:
        for i in range(int(seconds * rate)):
            w.write(
                Frame(
                    t=i / rate,
                    x_o=rng.normal(0, 0.05, (4, 3)),
                    f=rng.normal(0, 1.0, (4, 3)),
                    moment=rng.normal(0, 0.01, (4, 3)),
                    contact=rng.random(4) > 0.5,
                    q=rng.normal(0, 0.5, 16),
                    qd=np.zeros(16),
                    tau=np.zeros(16),
                )
            )


def start_server(data_dir: Path) -> tuple[subprocess.Popen, str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["serve", "--port", str(port), "--data-dir", str(data_dir), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(
        [sys.executable, "-c", SERVE, *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                return proc, base
        except httpx.TransportError:
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("server did not start")


def measure(client: httpx.Client, n: int, rng: np.random.Generator) -> dict[str, dict[str, float]]:
    """p50/p99 in ms of each endpoint over `n` requests (interleaved)."""
    times: dict[str, list[float]] = {"list": [], "frames": [], "targets": []}
    rec = "/api/recordings/bench/long"
    for _ in range(n):
        t0 = float(rng.uniform(0, 290))
        requests = {
            "list": ("/api/recordings", {}),
            "frames": (f"{rec}/frames", {"t0": t0, "t1": t0 + 10, "max_points": 300}),
            "targets": (f"{rec}/targets", {"k_f": float(rng.uniform(0, 0.02)), "max_points": 1000}),
        }
        for name, (url, params) in requests.items():
            start = time.perf_counter()
            r = client.get(url, params=params)
            times[name].append((time.perf_counter() - start) * 1e3)
            r.raise_for_status()
    return {
        k: {
            "p50_ms": round(float(np.percentile(v, 50)), 2),
            "p99_ms": round(float(np.percentile(v, 99)), 2),
        }
        for k, v in times.items()
    }


def replay_loop(base: str, demo_id: str, stop: threading.Event, done: list[str]) -> None:
    """Keep one replay job running until `stop`."""
    body = {"kind": "replay", "params": {"recording": {"task": "slide_cube", "id": demo_id}}}
    with httpx.Client(base_url=base, timeout=30) as c:
        while not stop.is_set():
            job = c.post("/api/jobs", json=body).json()
            while not stop.is_set():
                state = c.get(f"/api/jobs/{job['id']}").json()["state"]
                if state not in ("queued", "running"):
                    done.append(state)
                    break
                time.sleep(0.05)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=200, help="requests per endpoint and phase")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        synthetic_recording(data_dir / "bench" / "long.mcap")
        demo = collect("slide_cube", 1, 0, data_dir)["recordings"][0]
        proc, base = start_server(data_dir)
        rng = np.random.default_rng(1)
        try:
            with httpx.Client(base_url=base, timeout=30) as client:
                measure(client, 10, rng)  # warm the caches
                idle = measure(client, args.n, rng)
                stop, done = threading.Event(), []
                loader = threading.Thread(
                    target=replay_loop, args=(base, Path(demo).stem, stop, done)
                )
                loader.start()
                time.sleep(1.0)  # let the first worker spawn and start replaying
                loaded = measure(client, args.n, rng)
                stop.set()
                loader.join()
        finally:
            proc.terminate()
            proc.wait(timeout=20)
    result = {
        "benchmark": "server",
        "cpu_count": os.cpu_count(),
        "requests_per_endpoint": args.n,
        "recording": "300 s, 30 Hz, 4 fingers (9000 frames)",
        "idle": idle,
        "during_replay": loaded,
        "replays_finished": done.count("succeeded"),
        "replay_states": sorted(set(done)),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
