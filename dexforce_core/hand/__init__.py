"""The Allegro hand: model, scene building, runtime view, wrist camera."""

from dexforce_core.hand.allegro import (
    FINGERS,
    JOINT_NAMES,
    TIP_RADIUS_M,
    TORQUE_LIMIT_NM,
    load_allegro_spec,
    model_from_scene_xml,
    scene_assets,
)
from dexforce_core.hand.camera import WristCamera
from dexforce_core.hand.hand import Fingers, Hand, check_fingers, in_contact
from dexforce_core.hand.scene import PALM_DOWN_QUAT, HandCfg, build_hand_spec

__all__ = [
    "FINGERS",
    "JOINT_NAMES",
    "PALM_DOWN_QUAT",
    "TIP_RADIUS_M",
    "TORQUE_LIMIT_NM",
    "Fingers",
    "Hand",
    "HandCfg",
    "WristCamera",
    "build_hand_spec",
    "check_fingers",
    "in_contact",
    "load_allegro_spec",
    "model_from_scene_xml",
    "scene_assets",
]
