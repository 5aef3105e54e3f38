"""The right Allegro hand from MuJoCo Menagerie, as an editable `mujoco.MjSpec`.

Menagerie's model has position actuators (kp 10) and no sites, sensors or cameras;
`dexforce_core.hand.scene` adds those. This module only finds and parses the model.
"""

from __future__ import annotations

import os

import mujoco

from dexforce_core.errors import ModelUnavailableError
from dexforce_core.kinds import FINGERS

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


def model_from_scene_xml(scene_xml: str, timestep: float | None = None) -> mujoco.MjModel:
    """Compile a scene MJCF stored in a recording (it names Menagerie's Allegro meshes,
    which are resolved here, so no task code is needed to view or re-simulate it).

    MJCF keeps 6 significant digits; pass the recording's `meta.timestep` to restore the
    exact physics step (1/480 s has no short decimal form)."""
    try:
        import mujoco_menagerie

        assets = mujoco_menagerie.get(_ROBOT).assets(_ENTRY)
    except Exception as exc:
        raise ModelUnavailableError(f"cannot load Menagerie's {_ROBOT} meshes: {exc}") from exc
    try:
        model = mujoco.MjModel.from_xml_string(scene_xml, assets)
    except ValueError as exc:
        from dexforce_core.errors import RecordingError

        raise RecordingError(f"the recording's scene MJCF does not compile: {exc}") from exc
    if timestep is not None:
        model.opt.timestep = timestep
    return model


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
