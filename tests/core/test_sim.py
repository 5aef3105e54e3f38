"""The divergence guard: it trips on a blow-up, names the reason and the file holding the
last states, and those states restore the simulation."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from dexforce_core.errors import ConfigError, SimulationDivergedError
from dexforce_core.sim import GuardCfg, Sim, read_divergence_dump

BALL = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body name="ball" pos="0 0 0.1"><freejoint/><geom type="sphere" size="0.02" mass="0.1"/></body>
  </worldbody>
</mujoco>
"""


def _sim(tmp_path, **guard) -> Sim:
    return Sim(mujoco.MjModel.from_xml_string(BALL), GuardCfg(dump_dir=str(tmp_path), **guard))


def test_an_energy_blow_up_names_its_reason_and_the_saved_states(tmp_path):
    sim = _sim(tmp_path, check_every=2, history=4)
    sim.forward()
    for _ in range(10):
        sim.step()
    good = sim.get_state()
    sim.data.qvel[:3] = [500.0, 0.0, 0.0]  # 12.5 kJ: far beyond the 2 J cap
    with pytest.raises(SimulationDivergedError, match="kinetic energy") as err:
        sim.step()
    match = re.search(r"saved in (\S+\.npz)", str(err.value))
    assert match, str(err.value)
    times, states = read_divergence_dump(match.group(1))
    assert len(times) == 5 and states.shape == (5, len(good))  # 4 kept + the diverged one
    assert np.all(np.diff(times) > 0)
    sim.set_state(states[-2])  # the last state kept before the blow-up steps fine again
    sim.step()
    assert sim.time > times[-2]


def test_dumps_are_pruned_to_the_newest(tmp_path, monkeypatch):
    monkeypatch.setattr("dexforce_core.sim.DUMPS_KEPT", 3)
    sim = _sim(tmp_path)
    for _ in range(5):
        sim.forward()
        sim.data.qvel[:3] = [500.0, 0.0, 0.0]
        with pytest.raises(SimulationDivergedError):
            sim.step()
    assert len(list(tmp_path.glob("*.npz"))) == 3


def test_no_history_means_no_dump(tmp_path):
    sim = _sim(tmp_path, history=0)
    sim.forward()
    sim.data.qvel[:3] = [500.0, 0.0, 0.0]
    with pytest.raises(SimulationDivergedError) as err:
        sim.step()
    assert "saved in" not in str(err.value) and not list(tmp_path.glob("*"))


def test_a_warning_message_names_only_the_new_warnings(tmp_path):
    sim = _sim(tmp_path, check_every=1)
    sim.forward()
    sim.data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number = 1  # seen before the check
    sim._warn_seen = sim._warning_counts()
    sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1
    with pytest.raises(SimulationDivergedError, match="mjWARN_BADQACC") as err:
        sim.step()
    assert "CONTACTFULL" not in str(err.value)


def test_a_nan_command_is_refused_where_mujoco_would_ignore_it(tmp_path):
    slider = BALL.replace("<freejoint/>", '<joint name="x" type="slide" axis="1 0 0"/>')
    slider = slider.replace("</mujoco>", '<actuator><motor joint="x"/></actuator></mujoco>')
    sim = Sim(mujoco.MjModel.from_xml_string(slider), GuardCfg(dump_dir=str(tmp_path)))
    sim.forward()
    sim.data.ctrl[0] = np.nan
    with pytest.raises(SimulationDivergedError, match="non-finite motor command"):
        sim.step()


@pytest.mark.parametrize(
    ("kwargs", "what"),
    [
        ({"check_every": 0}, "check_every"),
        ({"check_every": True}, "check_every"),
        ({"history": -1}, "history"),
        ({"max_kinetic_energy": float("nan")}, "max_kinetic_energy"),
    ],
)
def test_guard_config_is_validated(kwargs, what):
    with pytest.raises(ConfigError, match=what):
        GuardCfg(**kwargs)
