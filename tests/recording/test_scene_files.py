"""A recording carries the files its scene MJCF names, so it compiles from the file alone."""

from __future__ import annotations

import struct

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader
from rec_helpers import JOINTS, make_frames, make_meta, write

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.hand import model_from_scene_xml
from dexforce_core.recording import RecordingReader, RecordingWriter, annotate, salvage
from dexforce_core.recording.scene_files import RESERVED, compile_scene, referenced_files

MESH_XML = """<mujoco model="tetra">
  <compiler meshdir="meshes"/>
  <asset><mesh name="tetra" file="tetra.stl"/></asset>
  <worldbody><body name="cube"><freejoint/><geom type="mesh" mesh="tetra"/></body></worldbody>
</mujoco>"""


def _stl(vertices: np.ndarray, faces: list[tuple[int, int, int]]) -> bytes:
    """A binary STL of the triangles `faces` over `vertices` (n, 3)."""
    out = [b"\0" * 80, struct.pack("<I", len(faces))]
    for a, b, c in faces:
        tri = vertices[[a, b, c]].astype("<f4")
        normal = np.cross(tri[1] - tri[0], tri[2] - tri[0]).astype("<f4")
        out.append(normal.tobytes() + tri.tobytes() + b"\0\0")
    return b"".join(out)


TETRA = _stl(
    np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.02]], float),
    [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)],
)
ASSETS = {"meshes/tetra.stl": TETRA}


def _write(path, **kw):
    return write(path, make_frames(5), scene_xml=MESH_XML, scene_assets=ASSETS, **kw)


def test_referenced_files_follow_the_compiler_directories():
    assert referenced_files(MESH_XML) == ["meshes/tetra.stl"]
    xml = (
        '<mujoco><compiler assetdir="a" texturedir="t"/><asset><mesh file="m.stl"/>'
        '<texture name="x" type="2d" file="x.png"/><mesh file="m.stl"/></asset></mujoco>'
    )
    assert referenced_files(xml) == ["a/m.stl", "t/x.png"]
    with pytest.raises(ConfigError, match="not valid XML"):
        referenced_files("<mujoco")


def test_assets_round_trip_and_compile_without_any_file_system(tmp_path):
    path = _write(tmp_path / "a.mcap")
    with RecordingReader(path) as rec:
        assert rec.scene_assets() == ASSETS
        model = model_from_scene_xml(rec.scene_xml, assets=rec.scene_assets())
    assert model.nmesh == 1 and model.mesh_vertnum[0] == 4
    with open(path, "rb") as f:  # a plain MCAP reader: every non-reserved attachment
        found = {a.name: a for a in make_reader(f).iter_attachments() if a.name not in RESERVED}
    assert found["meshes/tetra.stl"].media_type == "model/stl"
    assert mujoco.MjModel.from_xml_string(MESH_XML, {"meshes/tetra.stl": TETRA}).nmesh == 1


def test_annotate_and_salvage_keep_the_assets(tmp_path):
    path = _write(tmp_path / "a.mcap")
    annotate(path, success="success")
    with RecordingReader(path) as rec:
        assert rec.scene_assets() == ASSETS and rec.meta.success == "success"
    partial = path.rename(tmp_path / "b.mcap.partial")
    with RecordingReader(salvage(partial)) as rec:
        assert rec.scene_assets() == ASSETS


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"scene_assets": {}}, "missing: meshes/tetra.stl"),
        ({"scene_assets": {"scene.xml": TETRA}}, "not allowed"),
        ({"scene_assets": {"meshes/tetra.stl": "text"}}, "must be bytes"),
        ({"scene_assets": ASSETS, "scene_xml": None}, "without scene_xml"),
    ],
)
def test_a_scene_that_does_not_compile_from_its_assets_is_refused(tmp_path, kw, match):
    kw = {"scene_xml": MESH_XML, **kw}
    with pytest.raises(ConfigError, match=match):
        RecordingWriter(tmp_path / "a.mcap", make_meta(), joint_names=JOINTS, **kw)
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_compile_scene_names_what_is_missing():
    with pytest.raises(RecordingError, match="missing: meshes/tetra.stl"):
        compile_scene(MESH_XML, {})
