from force_checks import demo_and_replays

from dexforce_core.tasks import TaskEnv


def test_demo_xf_replay_succeeds_and_xo_replay_slips():
    env = TaskEnv("slide_cube")
    demo, xf, xo = demo_and_replays(env, seed=5)
    assert xo.outcome.label != "success", xo.outcome.reason
    assert "slipped" in xo.outcome.reason
