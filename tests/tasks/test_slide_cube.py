import numpy as np

from dexforce_core.control import force_informed_targets
from dexforce_core.pipeline import kinesthetic_demo, replay_targets
from dexforce_core.tasks import TaskEnv


def test_demo_xf_replay_succeeds_and_xo_replay_slips():
    env = TaskEnv("slide_cube")
    demo = kinesthetic_demo(env, seed=5)
    assert demo.outcome.label == "success", demo.outcome.reason
    f = demo.sensed["f"]
    assert 0.5 < np.linalg.norm(f, axis=-1).max() < 8.0  # a person's press, a few newtons
    assert demo.operator is not None and demo.operator.shape == demo.sensed["x_o"].shape
    xf = replay_targets(env, demo.init, force_informed_targets(demo.sensed["x_o"], f, 0.0045))
    assert xf.outcome.label == "success", xf.outcome.reason
    assert np.abs(xf.sensed["tau"]).max() <= 0.7 + 1e-9
    xo = replay_targets(env, demo.init, demo.sensed["x_o"])
    assert xo.outcome.label != "success", xo.outcome.reason
    assert "slipped" in xo.outcome.reason
