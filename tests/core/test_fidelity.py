"""Force fidelity on hand-made recordings (real MCAP files) with known forces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dexforce_core.errors import ConfigError
from dexforce_core.fidelity import Forces, fidelity_report, force_error, force_fidelity
from dexforce_core.recording import Frame, RecordingMeta, RecordingReader, RecordingWriter

FINGERS = ("ff", "th")


def write_forces(path: Path, f: np.ndarray, rate_hz: float = 30.0, stage: str = "kinesthetic"):
    """A recording whose frame i at i / rate_hz has forces f[i] (n, 3) N; read back."""
    n = f.shape[1]
    meta = RecordingMeta(
        task="slide_cube", seed=0, stage=stage, fingers=FINGERS[:n], rate_hz=rate_hz
    )
    with RecordingWriter(path, meta, joint_names=("j0",), scene_xml="<mujoco/>") as w:
        for i, f_i in enumerate(f):
            w.write(
                Frame(
                    t=i / rate_hz,
                    x_o=np.zeros((n, 3)),
                    f=f_i,
                    moment=np.zeros((n, 3)),
                    contact=np.linalg.norm(f_i, axis=-1) > 0.55,
                    q=np.zeros(1),
                    qd=np.zeros(1),
                    tau=np.zeros(1),
                )
            )
        w.finish()
    with RecordingReader(path) as reader:
        return Forces.of(reader.arrays(), reader.meta.fingers)


def steps(tmp_path: Path) -> tuple[Forces, Forces]:
    """ff: the demo presses 2 N over frames 30-59, the replay 3 N over 45-74 (of 90);
    th: both hold 1.5 N throughout."""
    f_d, f_r = np.zeros((90, 2, 3)), np.zeros((90, 2, 3))
    f_d[30:60, 0, 2], f_r[45:75, 0, 2] = -2.0, -3.0
    f_d[:, 1, 0] = f_r[:, 1, 0] = 1.5
    return write_forces(tmp_path / "demo.mcap", f_d), write_forces(
        tmp_path / "replay.mcap", f_r, stage="replay"
    )


def test_known_forces_give_the_known_rms_iou_and_peak_ratio(tmp_path):
    fid = force_fidelity(*steps(tmp_path))
    ff, th = fid.fingers["ff"], fid.fingers["th"]
    # ff: 15 frames demo only (error 2 N), 15 both (1 N), 15 replay only (3 N).
    assert ff.contact_frames == 45
    assert ff.rms_error_n == pytest.approx(np.sqrt((15 * 4 + 15 * 1 + 15 * 9) / 45))
    assert ff.rel_error == pytest.approx(np.sqrt(14 / 3) / np.sqrt(30 * 4 / 45))
    assert ff.contact_iou == pytest.approx(15 / 45)
    assert ff.peak_ratio == pytest.approx(1.5)
    assert (th.rms_error_n, th.rel_error, th.contact_iou, th.peak_ratio) == (0, 0, 1, 1)
    # Pooled over both fingers' 45 + 90 contact frames.
    pooled = fid.overall
    assert pooled.rms_error_n == pytest.approx(np.sqrt(210 / 135))
    assert pooled.rel_error == pytest.approx(np.sqrt(210 / (120 + 90 * 2.25)))
    assert pooled.contact_iou == pytest.approx((15 + 90) / 135)
    assert pooled.peak_ratio == pytest.approx(1.5)
    assert fid.n_frames == 90 and fid.rate_hz == pytest.approx(30.0)


def test_report_is_json_data_and_its_force_error_is_the_pooled_relative_rms(tmp_path):
    report = fidelity_report(*steps(tmp_path))
    assert report["available"] and set(report["fingers"]) == set(FINGERS)
    assert force_error(report) == report["overall"]["rel_error"] > 0
    assert force_error({"available": False, "reason": "x"}) is None


def ramps(t: np.ndarray, gain: float) -> np.ndarray:
    """|f| = gain (1 + t) N on both fingers: linear, so resampling is exact."""
    f = np.zeros((len(t), 2, 3))
    f[:, 0, 2] = -gain * (1 + t)
    f[:, 1, 1] = gain * (1 + t)
    return f


def test_different_rates_are_resampled_onto_one_clock(tmp_path):
    t_demo, t_50 = np.arange(91) / 30.0, np.arange(151) / 50.0  # both 0-3 s
    demo = write_forces(tmp_path / "d.mcap", ramps(t_demo, 1.0))
    at_50 = force_fidelity(demo, write_forces(tmp_path / "r50.mcap", ramps(t_50, 1.2), 50.0))
    at_30 = force_fidelity(demo, write_forces(tmp_path / "r30.mcap", ramps(t_demo, 1.2)))
    for fid in (at_50, at_30):
        assert fid.overall.rel_error == pytest.approx(0.2)
        assert fid.overall.contact_iou == 1.0
        assert fid.overall.peak_ratio == pytest.approx(1.2)
    assert at_50.rate_hz == pytest.approx(50.0) and at_50.n_frames == 151


def test_a_replay_held_longer_is_compared_over_the_demo(tmp_path):
    t_demo, t_long = np.arange(91) / 30.0, np.arange(106) / 30.0  # + 0.5 s of hold
    demo = write_forces(tmp_path / "d.mcap", ramps(t_demo, 1.0))
    f_long = ramps(t_long, 1.2)
    f_long[91:] *= 5.0  # whatever happens after the demo ends is not compared
    fid = force_fidelity(demo, write_forces(tmp_path / "r.mcap", f_long))
    assert fid.overall.rel_error == pytest.approx(0.2) and fid.n_frames == 91


def test_a_replay_that_stopped_early_is_refused(tmp_path):
    demo = write_forces(tmp_path / "d.mcap", ramps(np.arange(91) / 30.0, 1.0))
    short = write_forces(tmp_path / "r.mcap", ramps(np.arange(40) / 30.0, 1.0))
    with pytest.raises(ConfigError, match=r"covers 1\.300 s of the demo's 3\.000 s"):
        force_fidelity(demo, short)
    report = fidelity_report(demo, short)
    assert report == {"available": False, "reason": report["reason"]}
    assert "at least 90%" in report["reason"]


def test_broken_time_axes_and_finger_sets_are_refused():
    t = np.arange(30) / 30.0
    good = Forces(t, ramps(t, 1.0), FINGERS)
    backwards = Forces(t[::-1].copy(), ramps(t, 1.0), FINGERS)
    with pytest.raises(ConfigError, match="strictly increasing"):
        force_fidelity(good, backwards)
    with pytest.raises(ConfigError, match="differ from the demo's"):
        force_fidelity(good, Forces(t, ramps(t, 1.0)[:, :1], ("ff",)))
    with pytest.raises(ConfigError, match=r"shape \(T, n_fingers, 3\)"):
        force_fidelity(good, Forces(t, ramps(t, 1.0)[:5], FINGERS))
    nan = ramps(t, 1.0)
    nan[3, 0, 0] = np.nan
    with pytest.raises(ConfigError, match="finite"):
        force_fidelity(good, Forces(t, nan, FINGERS))


def test_finger_order_does_not_matter_and_no_contact_is_undefined_not_zero():
    t = np.arange(30) / 30.0
    f = ramps(t, 1.0)
    swapped = Forces(t, f[:, ::-1].copy(), FINGERS[::-1])
    assert force_fidelity(Forces(t, f, FINGERS), swapped).overall.rms_error_n == 0.0
    quiet = force_fidelity(Forces(t, f * 0.1, FINGERS), Forces(t, f * 0.2, FINGERS))
    assert quiet.overall.contact_frames == 0
    assert (quiet.overall.rms_error_n, quiet.overall.contact_iou) == (None, None)
    assert quiet.overall.peak_ratio == pytest.approx(2.0)  # defined without contact
