"""The 3D view: the MuJoCo scene drawn by mjviser, and the studio's overlays.

Overlays (each can be toggled in the "Overlays" folder):
- fingertips x_o: translucent blue spheres (Stage 1 when a replay is compared);
- Stage-2 fingertips in a compared replay: translucent green spheres;
- measured forces f: red arrows FORCE_M_PER_N long per newton (2 cm per N: a 2 N press
  sticks out of the finger), pointing along f with the head at the fingertip (f pushes
  into the object, so an arrow starting at the tip would be hidden inside it), each
  with a label of its magnitude at its tail;
- force-informed targets x_f = x_o + k_f f: orange cubes, with an "x_f" label.

Targets lie inside the object by design, and mesh overlays cannot be drawn through
the scene; the labels are (viser draws labels on top), so every arrow and target is
found from any camera. The View tab says the arrows' scale and has camera presets:
the contact close-up (on the fingertips), side and top.

`draw(view)` is called by the frame thread inside its `server.atomic()` block; the
mjviser scene is rebuilt only when the model changes (another task, or another initial
configuration that moves a fixture).
"""

from __future__ import annotations

import logging

import numpy as np
import viser
from mjviser import ViserMujocoScene

from dexforce_core.errors import ConfigError
from studio_ui.scene_model import SceneModel
from studio_ui.tracks import SceneView

log = logging.getLogger(__name__)

BLUE = (45, 115, 235)
GREEN = (40, 185, 95)
ORANGE = (245, 135, 25)
RED = (220, 38, 38)
FORCE_M_PER_N = 0.02
"""Arrow length per newton of force (1 N -> 2 cm)."""
MIN_ARROW_N = 0.05
"""Forces below this are not drawn (a zero-length arrow is hidden by the client)."""
TIP_RADIUS_M = 0.0135
TARGET_SIZE_M = 0.008


class ScenePanel:
    """Owns the drawn MuJoCo scene and the overlay handles; see the module docstring."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self._mj: ViserMujocoScene | None = None
        self._mj_key: tuple | None = None
        self._mj_nodes: list[viser.SceneNodeHandle] = []
        self._fingers: tuple[str, ...] = ()
        self.tips: dict[str, viser.IcosphereHandle] = {}
        self.stage2: dict[str, viser.IcosphereHandle] = {}
        self.targets: dict[str, viser.BoxHandle] = {}
        self.forces: viser.ArrowsHandle | None = None
        self.force_labels: dict[str, viser.LabelHandle] = {}
        self.target_labels: dict[str, viser.LabelHandle] = {}
        self.show = {"tips": True, "forces": True, "targets": True, "stage2": True}
        self.toggles: dict[str, viser.GuiCheckboxHandle] = {}
        self.camera_buttons: viser.GuiButtonGroupHandle | None = None
        self._tips_now: np.ndarray | None = None

    def add_gui(self, on_change) -> None:
        """Overlay checkboxes and a legend in the current GUI container."""
        labels = {
            "tips": "Fingertips (blue)",
            "stage2": "Stage-2 fingertips (green)",
            "forces": "Forces (red arrows)",
            "targets": "Targets x_o + k_f f (orange cubes)",
        }
        with self.server.gui.add_folder("Overlays"):
            for key, label in labels.items():
                box = self.server.gui.add_checkbox(label, initial_value=self.show[key])
                self.toggles[key] = box

                @box.on_update
                def _(event, key=key) -> None:
                    self.show[key] = bool(event.target.value)
                    on_change()

            self.legend = self.server.gui.add_markdown(scale_legend())
        self.camera_buttons = self.server.gui.add_button_group("Camera", tuple(CAMERA_PRESETS))

        @self.camera_buttons.on_click
        def _(event) -> None:
            self.set_camera(str(event.target.value))

    def set_camera(self, preset: str) -> None:
        """Point every open page's camera at the fingertips from the `preset` direction."""
        position, look_at = camera_pose(preset, self._tips_now)
        for client in self.server.get_clients().values():
            client.camera.look_at = look_at
            client.camera.position = position

    @property
    def mj_scene(self) -> ViserMujocoScene | None:
        return self._mj

    def draw(self, view: SceneView) -> None:
        """Pose the scene and overlays for one frame (call inside `server.atomic()`)."""
        self._use_model(view.scene)
        if self._mj is not None and view.data is not None:
            self._mj.update_from_mjdata(view.data)
        self._use_fingers(view.fingers)
        for k, name in enumerate(view.fingers):
            _place(self.tips[name], view.tips[k], self.show["tips"])
            stage2 = None if view.stage2_tips is None else view.stage2_tips[k]
            _place(self.stage2[name], stage2, self.show["stage2"])
            target = None if view.targets is None else view.targets[k]
            _place(self.targets[name], target, self.show["targets"])
        if self.forces is not None:
            points = arrow_points(view.force_at, view.forces)
            self.forces.points = points
            self.forces.visible = self.show["forces"]
            for k, name in enumerate(view.fingers):
                fmag = float(np.linalg.norm(view.forces[k]))
                label = self.force_labels[name]
                label.text = f"{fmag:.2f} N"
                _place(label, points[k, 0], self.show["forces"] and fmag >= MIN_ARROW_N)
                target = None if view.targets is None else view.targets[k]
                _place(self.target_labels[name], target, self.show["targets"])
        self._tips_now = np.asarray(view.tips)

    def clear(self) -> None:
        """Hide every overlay (nothing loaded)."""
        for handle in self._overlay_handles():
            handle.visible = False
        if self.forces is not None:
            self.forces.visible = False

    # -- internals ---------------------------------------------------------------------

    def _use_model(self, scene: SceneModel | None) -> None:
        key = None if scene is None else scene.key
        if key == self._mj_key:
            return
        for handle in self._mj_nodes:
            handle.remove()
        self._mj, self._mj_nodes, self._mj_key = None, [], key
        if scene is None:
            return
        before = set(_node_names(self.server))
        self._mj = ViserMujocoScene(self.server, scene.model, num_envs=1)
        self._mj.camera_tracking_enabled = False  # overlays are in world coordinates
        added = sorted(set(_node_names(self.server)) - before)
        tops = [n for n in added if not any(n.startswith(p + "/") for p in added if p != n)]
        self._mj_nodes = [h for n in tops if (h := self.server.scene.get_handle_by_name(n))]
        log.info("drawing model %s (%d scene nodes)", scene.key[:2], len(added))

    def _overlay_handles(self) -> list[viser.SceneNodeHandle]:
        return [
            *self.tips.values(), *self.stage2.values(), *self.targets.values(),
            *self.force_labels.values(), *self.target_labels.values(),
        ]  # fmt: skip

    def _use_fingers(self, fingers: tuple[str, ...]) -> None:
        if fingers == self._fingers:
            return
        for handle in self._overlay_handles():
            handle.remove()
        scene = self.server.scene
        self.tips = {
            f: scene.add_icosphere(f"/overlays/tips/{f}", TIP_RADIUS_M, BLUE, opacity=0.55)
            for f in fingers
        }
        self.stage2 = {
            f: scene.add_icosphere(f"/overlays/stage2/{f}", TIP_RADIUS_M, GREEN, opacity=0.55)
            for f in fingers
        }
        size = (TARGET_SIZE_M,) * 3
        self.targets = {f: scene.add_box(f"/overlays/targets/{f}", ORANGE, size) for f in fingers}
        self.force_labels = {
            f: scene.add_label(f"/overlays/labels/force/{f}", "", anchor="bottom-center")
            for f in fingers
        }
        self.target_labels = {
            f: scene.add_label(f"/overlays/labels/target/{f}", "x_f", anchor="top-center")
            for f in fingers
        }
        if self.forces is not None:
            self.forces.remove()  # one arrow per finger: rebuilt for a new finger set
        self.forces = scene.add_arrows(
            "/overlays/forces",
            np.zeros((len(fingers), 2, 3)),
            RED,
            shaft_radius=0.002,
            head_radius=0.005,
            head_length=0.008,
        )
        self._fingers = fingers


CAMERA_PRESETS: dict[str, tuple[float, float, float]] = {
    "contact close-up": (0.9, -0.75, 0.55),
    "side": (0.0, -1.0, 0.15),
    "top": (0.02, -0.05, 1.0),
}
"""Camera direction (from the fingertips towards the camera, world) per preset."""
CAMERA_DISTANCE_M = {"contact close-up": 0.2, "side": 0.3, "top": 0.3}
DEFAULT_LOOK_AT = (0.08, 0.04, 0.02)  # the fingertips' workspace, m
LIFT = 0.22  # how far below the fingertips the camera aims, per m of distance


def camera_pose(
    preset: str, tips: np.ndarray | None
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at) in m, world: `preset`'s view of the fingertips `tips` (n, 3)
    (the hand's workspace when none are drawn)."""
    if preset not in CAMERA_PRESETS:
        raise ConfigError(f"unknown camera preset {preset!r}; allowed: {', '.join(CAMERA_PRESETS)}")
    centre = np.asarray(DEFAULT_LOOK_AT) if tips is None or not len(tips) else np.mean(tips, 0)
    direction = np.asarray(CAMERA_PRESETS[preset])
    distance = CAMERA_DISTANCE_M[preset]
    position = centre + distance * direction / np.linalg.norm(direction)
    # Aim below the fingertips, so they sit in the view's upper half, clear of the timeline.
    look_at = centre - np.array([0.0, 0.0, LIFT * distance])
    return _triple(position - (centre - look_at)), _triple(look_at)


def scale_legend() -> str:
    return (
        f"**Scale**: force arrows {FORCE_M_PER_N * 100:g} cm per N (the label gives |f|); "
        "targets x_f = x_o + k_f f are the orange cubes, labelled x_f."
    )


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def arrow_points(tip: np.ndarray, force: np.ndarray) -> np.ndarray:
    """(n, 2, 3) arrow start/end points: along `force` (N), FORCE_M_PER_N long per newton,
    ending at `tip`; forces under MIN_ARROW_N get zero length (hidden)."""
    tip = np.asarray(tip, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    strong = np.linalg.norm(force, axis=-1, keepdims=True) >= MIN_ARROW_N
    start = tip - np.where(strong, force * FORCE_M_PER_N, 0.0)
    return np.stack([start, tip], axis=1)


def _place(handle: viser.SceneNodeHandle, position: np.ndarray | None, show: bool) -> None:
    if position is None or not show:
        handle.visible = False
        return
    handle.position = position
    handle.visible = True


def _node_names(server: viser.ViserServer) -> list[str]:
    # viser has no public listing of scene nodes; this is how the mjviser scene's own
    # nodes are found, so a model change can remove them (mjviser has no teardown).
    # The attribute is checked at start-up, see `viser_private`.
    return list(server.scene._handle_from_node_name)
