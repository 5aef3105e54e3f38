"""Benchmark the studio page: `python benchmarks/bench_ui.py [minutes]`.

Over a real websocket (`ViserProbe`, which speaks viser's protocol like the browser):
- scrub: the timeline slider is moved to random times of a synthetic recording
  (`minutes` long, default 5, written with RecordingWriter in a temp dir); latency is
  from sending the slider change to receiving the scene update for that frame (the
  blue fingertip sphere at that frame's x_o), so it includes the server's work, the
  send and the local network hop;
- playback: scene updates received per second while playing at 1x;
- live: scene updates per second while the live session runs and a gizmo is dragged
  at 20 Hz, and the sim's real-time factor.
Prints one JSON line, last, with the quality bars (scrub p95 <= 30 ms, >= 30 updates/s).
"""

from __future__ import annotations

import json
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

TASK = "slide_cube"


def synthetic_recording(root: Path, minutes: float) -> tuple[str, int]:
    """A `minutes`-long 30 Hz slide_cube recording: the finger circles, presses, lets go."""
    from dexforce_core.hand import JOINT_NAMES
    from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter
    from dexforce_core.tasks import TaskEnv

    env = TaskEnv(TASK)
    init = env.task.sample(np.random.default_rng(0), "default")
    meta = RecordingMeta(task=TASK, seed=0, stage="kinesthetic", fingers=("ff",),
                         extra={"init": init, "variant": "default"})  # fmt: skip
    n = int(minutes * 60 * 30)
    path = root / TASK / "kin-bench.mcap"
    path.parent.mkdir(parents=True)
    rng = np.random.default_rng(1)
    with RecordingWriter(
        path, meta, joint_names=JOINT_NAMES, scene_xml=env.scene_xml, scene_assets=env.scene_assets
    ) as w:
        for i in range(n):
            t = i / 30.0
            phase = np.sin(2 * np.pi * t / 5.0)
            q = env.task.posture + 0.2 * phase
            f = np.array([[0.0, 0.0, -max(0.0, 3.0 * phase)]]) + 0.05 * rng.standard_normal((1, 3))
            w.write(
                Frame(
                    t=t,
                    # the drift keeps every frame's x_o distinct: viser drops unchanged poses
                    x_o=np.array([[0.08 + 0.02 * phase, 0.05 + 1e-6 * i, 0.03]]),
                    f=f,
                    moment=np.zeros((1, 3)),
                    contact=np.array([phase > 0.2]),
                    q=q,
                    qd=np.zeros(16),
                    tau=np.zeros(16),
                    objects={
                        "cube": (
                            np.array([0.085 - 0.01 * phase, 0.05, 0.01]),
                            np.array([1.0, 0.0, 0.0, 0.0]),
                        )
                    },
                )  # fmt: skip
            )
    return "kin-bench", n


def scrub_latencies(studio, probe, n: int = 200) -> list[float]:
    track = studio.playback.primary
    rng = np.random.default_rng(2)
    out = []
    for i in rng.choice(len(track.t) - 1, size=n, replace=False):
        i = int(i)
        want = track.arrays["x_o"][i, 0]
        sent = probe.set_gui(studio.timeline.slider, float(track.t[i]))
        got = probe.wait_for(
            lambda m, want=want: (
                m.type == "SetPositionMessage"
                and m.fields["name"] == "/overlays/tips/ff"
                and np.allclose(m.fields["position"], want, atol=1e-6)
            ),
            after=sent,
        )
        out.append(got.t - sent)
        time.sleep(0.01)
    return out


def updates_per_s(probe, seconds: float, during=None) -> float:
    """Windows carrying a fingertip-sphere update received per second."""
    probe.clear()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if during is not None:
            during()
        time.sleep(0.05)
    windows = {m.t for m in list(probe.received) if m.fields.get("name") == "/overlays/tips/ff"}
    return len(windows) / seconds


def run(minutes: float) -> dict:
    from studio_ui.app import standalone_studio

    sys.path.insert(0, str(REPO / "tests" / "ui"))  # the test suite's websocket client
    from viser_probe import ViserProbe

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rec_id, n_frames = synthetic_recording(Path(tmp), minutes)
        write_s = time.perf_counter() - t0
        with standalone_studio(Path(tmp)) as studio:
            services, server = studio.services, studio.server
            t0 = time.perf_counter()
            studio.load_recording(TASK, rec_id)
            load_s = time.perf_counter() - t0
            with ViserProbe(f"ws://127.0.0.1:{server.get_port()}") as probe:
                scrub = np.array(scrub_latencies(studio, probe)) * 1e3
                studio.toggle_play()
                playback = updates_per_s(probe, 5.0)
                studio.toggle_play()
                studio.live.reset(TASK, 0)
                studio.live._play()
                tip = services.live.snapshot().frame.x_o[0]
                sim0, wall0 = services.live.snapshot().sim_time, time.perf_counter()
                k = [0]

                def drag() -> None:
                    k[0] += 1
                    probe.drag("/live/operator/ff", tuple(tip + [0, 0, 0.01 * np.sin(k[0] / 10)]))

                live = updates_per_s(probe, 5.0, during=drag)
                realtime = (services.live.snapshot().sim_time - sim0) / (
                    time.perf_counter() - wall0
                )
    return {
        "recording_minutes": minutes,
        "frames": n_frames,
        "write_s": round(write_s, 2),
        "load_s": round(load_s, 3),
        "scrub_ms": {
            "n": len(scrub),
            "p50": round(float(np.percentile(scrub, 50)), 2),
            "p95": round(float(np.percentile(scrub, 95)), 2),
            "max": round(float(scrub.max()), 2),
        },
        "playback_1x_updates_per_s": round(playback, 1),
        "live_updates_per_s": round(live, 1),
        "live_realtime_factor": round(realtime, 3),
        "bars": {
            "scrub_p95_le_30ms": bool(np.percentile(scrub, 95) <= 30.0),
            "playback_ge_30_per_s": bool(playback >= 30.0),
            "live_ge_30_per_s": bool(live >= 30.0),
        },
    }


if __name__ == "__main__":
    logging.basicConfig(level=logging.WARNING)
    print(json.dumps(run(float(sys.argv[1]) if len(sys.argv) > 1 else 5.0)))
