"""File-level pipeline: collect -> replay -> sweep on real recordings."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dexforce_core.errors import ConfigError
from dexforce_core.fidelity import Forces, force_error, force_fidelity
from dexforce_core.pipeline import (
    collect,
    kinesthetic_demo,
    replay,
    replay_all,
    replay_targets,
    sweep,
)
from dexforce_core.recording import RecordingReader
from dexforce_core.tasks import TaskEnv


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    result = collect("slide_cube", 1, 0, out)
    assert result["succeeded"] == 1
    return out, result["recordings"][0]


def test_collect_writes_labelled_kinesthetic_recordings(demo_file):
    _, path = demo_file
    reader = RecordingReader(path, validate=True)
    assert reader.meta.stage == "kinesthetic" and reader.meta.success == "success"
    arrays = reader.arrays()
    assert arrays["operator"].shape == arrays["x_o"].shape  # recorded, never used as actions
    assert reader.meta.extra["init"]["cube_xy"]


def test_scene_xml_in_recording_compiles_alone(demo_file):
    from dexforce_core.hand import model_from_scene_xml

    reader = RecordingReader(demo_file[1])
    model = model_from_scene_xml(reader.scene_xml, reader.meta.timestep, reader.scene_assets())
    env = TaskEnv("slide_cube")
    assert (model.nbody, model.nq, model.nu) == (env.model.nbody, env.model.nq, env.model.nu)
    assert model.opt.timestep == env.model.opt.timestep


def test_the_mjcf_compiles_from_the_files_attachments_alone(demo_file):
    """A plain MCAP reader and MuJoCo, no Menagerie: the meshes travel in the recording."""
    import mujoco
    from mcap.reader import make_reader

    with open(demo_file[1], "rb") as f:
        attachments = {a.name: a for a in make_reader(f).iter_attachments()}
    xml = attachments.pop("scene.xml").data.decode()
    attachments.pop("dexforce/arrays.bin")
    assert all(a.media_type == "model/stl" for a in attachments.values())
    model = mujoco.MjModel.from_xml_string(xml, {n: a.data for n, a in attachments.items()})
    env = TaskEnv("slide_cube")
    assert model.nmesh == env.model.nmesh == len(attachments) == 11
    np.testing.assert_array_equal(model.mesh_vert, env.model.mesh_vert)


@pytest.fixture(scope="module")
def replay_file(demo_file, tmp_path_factory):
    """A Stage-2 replay of the demo with 128x128 wrist images (its result dict)."""
    return replay(demo_file[1], tmp_path_factory.mktemp("stage2"), images=True)


def test_replay_records_stage2_with_images(demo_file, replay_file):
    out, path = demo_file
    result = replay_file
    assert result["outcome"] == "success"
    reader = RecordingReader(result["recording"], validate=True)
    assert reader.meta.stage == "replay" and reader.meta.k_f == 0.0045
    assert reader.meta.source_id in path
    assert reader.has_images and reader.image_at(1.0).shape == (128, 128, 3)
    src = RecordingReader(path).arrays()
    np.testing.assert_allclose(
        reader.arrays()["targets"], src["x_o"] + 0.0045 * src["f"], atol=1e-9
    )
    # The fidelity against the demo, in the job's JSON and the replay's metadata alike.
    fid = result["fidelity"]
    assert fid == reader.meta.extra["fidelity"] and fid["available"]
    expected = force_fidelity(
        Forces.of(src, ("ff",)), Forces.of(reader.arrays(), reader.meta.fingers)
    )
    assert fid["overall"]["rel_error"] == pytest.approx(expected.overall.rel_error, abs=1e-6)
    assert fid["fingers"]["ff"]["rms_error_n"] > 0 and 0.5 < fid["overall"]["contact_iou"] <= 1


def test_a_real_replay_exports_to_lerobot_and_zarr(replay_file, tmp_path):
    import zarr

    from dexforce_core.interop.export import export

    lerobot = export("lerobot", [replay_file["recording"]], tmp_path / "ds", fps=10)
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["features"]["observation.images.wrist"]["shape"] == [128, 128, 3]
    dp = export("zarr", [replay_file["recording"]], tmp_path / "dp.zarr")
    root = zarr.open_group(str(tmp_path / "dp.zarr"), mode="r")
    with RecordingReader(replay_file["recording"]) as rec:
        n = len(rec.times)
        np.testing.assert_array_equal(root["data/img"][n // 2], rec.image_at(rec.times[n // 2]))
    assert root["meta/episode_ends"][:].tolist() == [n] == [dp["frames"]]
    assert lerobot["frames"] == len(range(0, n, 3))


def test_replay_observed_targets_fails(demo_file, tmp_path):
    _, path = demo_file
    result = replay(path, tmp_path, targets="observed")
    assert result["outcome"] != "success" and result["k_f"] == 0.0


@pytest.mark.parametrize("k_f", [float("nan"), -0.1, 0.2])
def test_replay_rejects_bad_k_f(demo_file, tmp_path, k_f):
    with pytest.raises(ConfigError, match="k_f"):
        replay(demo_file[1], tmp_path, k_f=k_f)


def test_sweep_range_contains_default_and_excludes_zero(demo_file):
    reports: list[tuple[float, str]] = []
    result = sweep(
        demo_file[1], workers=2, step=0.001, progress=lambda f, m: reports.append((f, m))
    )
    fractions = [f for f, _ in reports]
    assert fractions == sorted(fractions), "progress went backwards"  # down, then up
    assert fractions[-1] == 1.0 and len(fractions) >= 3
    # Honest: the fraction is the share of replays done out of those still possible.
    assert fractions[0] <= 2 / 3
    assert result["default_ok"]
    assert 0 < result["k_min"] <= 0.0045 <= result["k_max"] < 0.025
    labels = {round(k, 4): lab for k, lab, *_ in result["trials"]}
    assert labels[0.0045] == "success"
    errors = {round(k, 4): force_error(fid) for k, _, _, fid in result["trials"]}
    assert all(e is not None and e > 0 for e in errors.values())
    # x_f = x_o + k_f f with k_f > 1/k_p overshoots the demo's forces: more k_f, more error.
    assert errors[0.0045] < errors[0.0065] < errors[0.0085]


def test_sweep_independent_of_workers_and_backend(demo_file, ray_cluster):
    runs = {
        (backend, workers): sweep(demo_file[1], workers=workers, backend=backend, step=0.002)
        for backend, workers in (("local", 1), ("local", 2), ("ray", 2))
    }
    one = runs["local", 1]
    assert one["default_ok"] and one["speculative"] == 0  # one worker never speculates
    for (backend, workers), run in runs.items():
        assert (run["backend"], run["workers"]) == (backend, workers)
        # the same range and the same trials (k_f, label, reason), speculative ones dropped
        assert (run["k_min"], run["k_max"]) == (one["k_min"], one["k_max"])
        assert run["trials"] == one["trials"]
    ks = [t[0] for t in one["trials"]]
    assert ks == sorted(ks) and [t[1] for t in one["trials"]].count("success") == len(ks) - 2


def test_collect_labels_do_not_depend_on_the_pool(tmp_path, ray_cluster):
    made = {
        setup: collect("slide_cube", 2, 5, tmp_path / f"{setup[0]}{setup[1]}", workers=setup[1],
                       backend=setup[0])
        for setup in (("local", 1), ("local", 2), ("ray", 2))
    }  # fmt: skip
    first = made["local", 1]
    for result in made.values():
        assert result["outcomes"] == first["outcomes"]
        seeds = [RecordingReader(p).meta.seed for p in result["recordings"]]
        assert seeds == [5, 6]  # results in seed order, whichever worker finished first
        x_o = [RecordingReader(p).arrays()["x_o"] for p in result["recordings"]]
        for a, b in zip(x_o, [RecordingReader(p).arrays()["x_o"] for p in first["recordings"]],
                        strict=True):  # fmt: skip
            np.testing.assert_array_equal(a, b)


def test_replay_all_reports_every_recordings_outcome(demo_file, tmp_path, ray_cluster):
    _, path = demo_file
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not a recording")
    sources = [path, broken, path]
    results = [
        replay_all(sources, tmp_path / backend, workers=2, backend=backend)
        for backend in ("local", "ray")
    ]
    for result in results:
        assert result["n"] == 3 and result["counts"]["error"] == 1
        assert result["counts"]["success"] == result["succeeded"] == 2
        first, bad, again = result["replays"]
        assert bad["source"] == str(broken) and bad["outcome"] is None
        assert "RecordingError" in bad["error"]
        assert first["outcome"] == again["outcome"] == "success"
        assert first["recording"] != again["recording"]  # two replays, two files
        assert RecordingReader(first["recording"]).meta.stage == "replay"
    with pytest.raises(ConfigError, match="k_f"):
        replay_all(sources, tmp_path, k_f=float("nan"))
    with pytest.raises(ConfigError, match="1 to"):
        replay_all([], tmp_path)


def test_divergence_is_reported_not_raised():
    env = TaskEnv("slide_cube")
    demo = kinesthetic_demo(env, 0)
    env.model.opt.timestep = 0.2  # far beyond stability
    ep = replay_targets(env, demo.init, demo.arrays["x_o"] + 0.02)
    assert ep.outcome.label == "failure" and "diverged" in ep.outcome.reason


def test_cli_replay_prints_json(demo_file, tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "dexforce_core.cli",
            "replay",
            demo_file[1],
            "--data-dir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1])["outcome"] == "success"
    bad = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "replay", demo_file[1], "--k-f", "nan"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "k_f" in bad.stderr


def test_cli_replays_a_tasks_labelled_demos_in_parallel(demo_file, tmp_path):
    data, _ = demo_file
    out = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "replay", "--task", "slide_cube",
         "--label", "success", "--data-dir", str(data), "--workers", "2"],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    kinesthetic = [r["source"] for r in result["replays"]]
    assert len(kinesthetic) == result["n"] >= 1 and result["counts"]["error"] == 0
    assert all(RecordingReader(s).meta.stage == "kinesthetic" for s in kinesthetic)
    bad = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "replay", "--label", "success"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "--label needs --task" in bad.stderr


def test_load_demo_leaves_no_file_open(demo_file):
    import os

    from dexforce_core.pipeline import load_demo

    def open_on(path) -> int:
        fds = os.listdir("/proc/self/fd")
        return sum(1 for fd in fds if os.path.realpath(f"/proc/self/fd/{fd}") == str(path))

    demo = load_demo(demo_file[1])
    assert demo.init and demo.x_o.shape == demo.f.shape and demo.id in str(demo_file[1])
    assert open_on(os.path.realpath(demo_file[1])) == 0


@pytest.mark.parametrize(("n", "seed"), [(True, 0), (1, True), (0, 0), (1, -1), (1.0, 0)])
def test_collect_takes_counts_and_seeds_as_integers_only(n, seed, tmp_path):
    with pytest.raises(ConfigError, match="n|seed"):
        collect("slide_cube", n, seed, tmp_path)
    assert not any(tmp_path.iterdir())  # refused before anything was written
