"""/scene/models draws the whole scene in Foxglove: hand meshes and objects, locked to /tf."""

from __future__ import annotations

import base64
import io
import json

import jsonschema
import numpy as np
import pytest
import trimesh
from mcap.reader import make_reader
from rec_helpers import demo_recording, foxglove_schema_dir

from dexforce_core.hand import JOINT_NAMES
from dexforce_core.recording import RecordingWriter
from dexforce_core.recording import topics as tp
from dexforce_core.tasks import TaskEnv
from dexforce_core.transforms import mat_from_quat


def _topics(path) -> dict[str, list[tuple[int, dict]]]:
    out: dict[str, list[tuple[int, dict]]] = {}
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((m.log_time, json.loads(m.data)))
    return out


def _rigid(pose: dict) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of a Foxglove pose (quaternion x y z w)."""
    q = pose["orientation"]
    R = mat_from_quat(np.array([q["w"], q["x"], q["y"], q["z"]]))
    return R, np.array([pose["position"][k] for k in "xyz"])


def _tf(message: dict) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    for t in message["transforms"]:
        pose = {"orientation": t["rotation"], "position": t["translation"]}
        out[t["child_frame_id"]] = _rigid(pose)
    return out


def test_primitives_are_locked_to_their_bodies_frames_and_published_once(tmp_path):
    topics = _topics(demo_recording(tmp_path))
    [(t_ns, update)] = topics[tp.SCENE_MODELS]
    assert t_ns == topics[tp.FINGERTIPS][0][0]  # at the first frame
    entities = {e["frame_id"]: e for e in update["entities"]}
    assert set(entities) == {"world", "object/cube", "palm"}  # not the unframed free body
    assert all(
        e["frame_locked"] and e["lifetime"] == {"sec": 0, "nsec": 0} for e in entities.values()
    )
    tf_frames = {t["child_frame_id"] for t in topics[tp.TF][0][1]["transforms"]}
    assert set(entities) - {"world"} <= tf_frames
    [table] = entities["world"]["cubes"]  # the group-3 sphere is hidden, so not drawn
    assert table["size"] == pytest.approx({"x": 0.6, "y": 0.6, "z": 0.02})
    assert table["pose"]["position"] == pytest.approx({"x": 0.0, "y": 0.0, "z": -0.01})
    cube = entities["object/cube"]
    assert cube["cubes"][0]["color"] == pytest.approx({"r": 0.8, "g": 0.2, "b": 0.2, "a": 1.0})
    [handle] = cube["cylinders"]  # the welded capsule: a cylinder and two end spheres
    assert handle["size"] == pytest.approx({"x": 0.01, "y": 0.01, "z": 0.02})
    ends = sorted(s["pose"]["position"]["z"] for s in cube["spheres"])
    assert ends == pytest.approx([0.02, 0.04])
    [cylinder] = entities["palm"]["cylinders"]
    R, p = _rigid(cylinder["pose"])
    np.testing.assert_allclose(R[:, 2], [0, -1, 0], atol=1e-9)  # euler 90 deg about x
    np.testing.assert_allclose(p, [0, 0, 0.02], atol=1e-12)


def test_foxglove_math_puts_every_hand_mesh_where_mujoco_has_it(tmp_path):
    """What Foxglove's 3D panel computes (the /tf frame of the entity, then the model's
    pose, then the GLB's vertices) lands on MuJoCo's own world vertices of each geom."""
    env = TaskEnv("open_airpods")
    env.reset(seed=0)
    path = tmp_path / "a.mcap"
    kw = {"scene_xml": env.scene_xml, "scene_assets": env.scene_assets}
    with RecordingWriter(path, env.meta("kinesthetic", 0), joint_names=JOINT_NAMES, **kw) as w:
        for i in range(3):
            if i:
                env.step_frame()
            w.write(env.frame())
    topics = _topics(path)
    [(_, update)] = topics[tp.SCENE_MODELS]
    schemas = foxglove_schema_dir()
    if schemas is not None:  # Foxglove's own SceneUpdate schema accepts the embedded models
        schema = json.loads((schemas / "SceneUpdate.json").read_text())
        jsonschema.Draft202012Validator(schema).validate(update)
    tf = _tf(topics[tp.TF][-1][1])  # the last frame: the state env.data holds now
    frames = {e["frame_id"] for e in update["entities"]}
    assert {"world", "palm", "ff_distal", "th_tip", "object/case", "object/lid"} <= frames
    placed = []
    for entity in update["entities"]:
        R_f, p_f = tf.get(entity["frame_id"], (np.eye(3), np.zeros(3)))  # "world": identity
        for model in entity["models"]:
            assert model["media_type"] == "model/gltf-binary" and model["override_color"]
            data = io.BytesIO(base64.b64decode(model["data"]))
            [mesh] = trimesh.load(data, file_type="glb", process=False).geometry.values()
            R_m, p_m = _rigid(model["pose"])
            placed.append(mesh.vertices @ (R_f @ R_m).T + R_f @ p_m + p_f)
    m, d = env.model, env.data
    expected = []
    for g in range(m.ngeom):
        if m.geom_type[g] == 7 and m.geom_group[g] < 3:  # visible meshes
            mesh = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
            expected.append(v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
    assert len(placed) == len(expected) == 21  # every visual mesh of the hand
    for world in expected:
        errors = [np.abs(p - world).max() for p in placed if p.shape == world.shape]
        assert min(errors) < 1e-5  # float32 vertices in a ~0.2 m scene
