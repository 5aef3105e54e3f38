"""The checks every task shares: seeded resets are deterministic and step cleanly; a
scripted demo succeeds with a person's forces, its force-informed replay succeeds within
the torque limits, and its x_o replay is returned for the task's own assertion (the
motion without the forces)."""

import numpy as np

from dexforce_core.control import force_informed_targets
from dexforce_core.pipeline import Episode, kinesthetic_demo, replay_targets
from dexforce_core.tasks import TaskEnv


def demo_and_replays(
    env: TaskEnv, seed: int, k_f: float = 0.0045
) -> tuple[Episode, Episode, Episode]:
    demo = kinesthetic_demo(env, seed=seed)
    assert demo.outcome.label == "success", demo.outcome.reason
    x_o, f = demo.arrays["x_o"], demo.arrays["f"]
    assert 0.5 < np.linalg.norm(f, axis=-1).max() < 8.0  # a person's press or pinch: a few newtons
    assert "operator" in demo.arrays and demo.arrays["operator"].shape == x_o.shape
    xf = replay_targets(env, demo.init, force_informed_targets(x_o, f, k_f))
    assert xf.outcome.label == "success", xf.outcome.reason
    assert np.abs(xf.arrays["tau"]).max() <= 0.7 + 1e-9
    xo = replay_targets(env, demo.init, x_o)
    return demo, xf, xo


def check_seeded_reset(env: TaskEnv, obj: str) -> None:
    """Seed 7 twice gives the same configuration and `obj` pose, seed 8 another; ten frames
    under impedance stay finite, and the untouched task is a failure."""
    a = env.reset(seed=7)
    pose_a = np.concatenate(env.object_poses()[obj])
    assert env.reset(seed=7) == a
    np.testing.assert_array_equal(pose_a, np.concatenate(env.object_poses()[obj]))
    assert env.reset(seed=8) != a
    assert not np.allclose(pose_a, np.concatenate(env.object_poses()[obj]))
    env.use_impedance()
    for _ in range(10):
        env.step_frame()
    assert np.all(np.isfinite(env.data.qpos)) and np.all(np.isfinite(env.data.qvel))
    assert env.outcome().label == "failure"
