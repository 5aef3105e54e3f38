"""The right Allegro hand from MuJoCo Menagerie, as an editable `mujoco.MjSpec`.

Menagerie's model has position actuators (kp 10) and no sites, sensors or cameras;
`dexforce_core.hand.scene` adds those. This module only finds and parses the model.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import mujoco

from dexforce_core.errors import ModelUnavailableError
from dexforce_core.kinds import FINGERS
from dexforce_core.recording.scene_files import compile_scene, referenced_files

JOINT_NAMES: tuple[str, ...] = tuple(f"{f}j{i}" for f in FINGERS for i in range(4))

TORQUE_LIMIT_NM = 0.7
"""Peak joint torque of the Allegro Hand V4 (Wonik Robotics spec sheet: 0.7 N m)."""

# Distance along each tip body's z axis from the tip body origin (the distal weld) to
# the base of the white fingertip (where the real F/T sensor sits) and to the centre of
# the tip capsule's distal hemisphere (the point we call the fingertip, x_o).
SENSOR_OFFSET_M = {"ff": 0.0267, "mf": 0.0267, "rf": 0.0267, "th": 0.0423}
TIP_OFFSET_M = {"ff": 0.029, "mf": 0.029, "rf": 0.029, "th": 0.043}

TIP_RADIUS_M = 0.012
"""Radius of the fingertip capsules (Menagerie's collision geometry): how far a fingertip
centre stays from a surface it touches."""

_ROBOT, _ENTRY = "wonik_allegro", "right_hand"


def model_from_scene_xml(
    scene_xml: str, timestep: float | None = None, assets: Mapping[str, bytes] | None = None
) -> mujoco.MjModel:
    """Compile a scene MJCF stored in a recording, so no task code is needed to view or
    re-simulate it.

    `assets` are the files it names as the recording stores them
    (`RecordingReader.scene_assets()`); when there are none (recordings written before
    they were stored), Menagerie's Allegro meshes are resolved here instead.
    MJCF keeps 6 significant digits; pass the recording's `meta.timestep` to restore the
    exact physics step (1/480 s has no short decimal form).

    Raises:
        RecordingError: it does not compile.
        ModelUnavailableError: no assets given and Menagerie cannot be loaded.
    """
    model = compile_scene(scene_xml, assets if assets else _menagerie_assets())
    if timestep is not None:
        model.opt.timestep = timestep
    return model


def scene_assets(scene_xml: str) -> dict[str, bytes]:
    """The files `scene_xml` names (path as the MJCF resolves it -> bytes), taken from
    Menagerie's Allegro: what a recording stores to compile on its own.

    Raises:
        ModelUnavailableError: Menagerie cannot be loaded, or lacks a named file.
    """
    menagerie = _menagerie_assets()
    names = referenced_files(scene_xml)
    missing = [n for n in names if n not in menagerie]
    if missing:
        raise ModelUnavailableError(
            f"the scene names files that Menagerie's {_ROBOT} lacks: {', '.join(missing)}"
        )
    return {n: menagerie[n] for n in names}


def _menagerie_assets() -> dict[str, bytes]:
    try:
        import mujoco_menagerie

        return mujoco_menagerie.get(_ROBOT).assets(_ENTRY)
    except Exception as exc:  # the package raises several types (download, checksum, IO)
        raise ModelUnavailableError(f"cannot load Menagerie's {_ROBOT} meshes: {exc}") from exc


def load_allegro_spec() -> mujoco.MjSpec:
    """Parse Menagerie's right Allegro hand.

    Uses `MENAGERIE_ROOT` when set (offline copy), else the `mujoco-menagerie`
    package's cache, downloading on first use.

    Raises:
        ModelUnavailableError: neither the offline copy nor a download worked.
    """
    try:
        import mujoco_menagerie

        return mujoco_menagerie.get(_ROBOT).spec(_ENTRY)
    except Exception as exc:  # the package raises several types (download, checksum, IO)
        root = os.environ.get("MENAGERIE_ROOT")
        where = f"MENAGERIE_ROOT={root!r}" if root else "MENAGERIE_ROOT is not set"
        raise ModelUnavailableError(
            f"cannot load Menagerie's {_ROBOT}/{_ENTRY} ({where}; download failed or offline: "
            f"{exc}). Set MENAGERIE_ROOT to a folder holding {_ROBOT}/ (for example "
            f"../shared/menagerie) or connect to the internet once to fill the cache."
        ) from exc
