"""The wrist-camera image, in a panel beside the 3D view that stays open.

For a recording, Stage-2 replays (run with images) and rollouts carry /camera/wrist;
the image nearest the timeline's time is decoded (`RecordingReader.image_at`) only
when that nearest image changes, so playback at 4x decodes at most one image per drawn
frame; a recording without images says so and how to make some. In live teaching the
frame thread renders the wrist camera from the live pose at LIVE_HZ (a reduced rate:
one 128x128 render costs ~15-30 ms on the CPU), with its own renderer and model copy.
"""

from __future__ import annotations

import copy
import logging

import numpy as np
import viser

from dexforce_core.errors import DexForceError
from dexforce_core.hand import WristCamera
from studio_ui.scene_model import SceneModel
from studio_ui.tracks import Track

log = logging.getLogger(__name__)

PLACEHOLDER = np.full((96, 128, 3), 40, dtype=np.uint8)
NO_IMAGE = ("", -1)
LIVE_HZ = 4.0
NO_IMAGES_TEXT = "No wrist images in this recording: Stage 2 *with wrist images* records them."


class WristPanel:
    """A floating panel with the wrist image and a caption (call from the frame thread)."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.panel = server.gui.add_panel()
        with self.panel.add_tab("Wrist camera", viser.Icon.CAMERA):
            self.image = server.gui.add_image(PLACEHOLDER, format="jpeg")
            self.caption = server.gui.add_markdown("")
        self.panel.float(x=15, y=15, width=240)
        self._shown: tuple[str, int] = ("start", 0)
        self._camera: WristCamera | None = None
        self._camera_key: tuple | None = None
        self._last_live = -1.0
        self.live_frames = 0

    def show(self, track: Track | None, t: float) -> None:
        """Show `track`'s image nearest `t` s (call in the frame's atomic block)."""
        if track is None or not track.has_images:
            if self._shown != NO_IMAGE:
                self.image.image = PLACEHOLDER
                self.caption.content = NO_IMAGES_TEXT
                self._shown = NO_IMAGE
            return
        image_t = track.arrays["image_t"]
        i = int(np.argmin(np.abs(image_t - t)))
        key = (track.name, i)
        if key == self._shown:
            return
        image = track.reader.image_at(float(image_t[i]))
        if image is not None:
            self.image.image = image
            self.caption.content = f"t = {image_t[i]:.2f} s · {image.shape[1]}x{image.shape[0]}"
        self._shown = key

    def show_live(self, scene: SceneModel | None, sim_time: float, now: float) -> None:
        """Render the wrist camera of the live pose in `scene` (at most LIVE_HZ per s)."""
        if scene is None or now - self._last_live < 1.0 / LIVE_HZ:
            return
        self._last_live = now
        try:
            camera = self._camera_for(scene)
            image = camera.render(scene.data)
        except (DexForceError, KeyError, RuntimeError) as exc:  # no wrist camera, no GL
            self.caption.content = f"No live wrist view: {exc}"
            return
        self.image.image = image
        self.caption.content = f"live · t = {sim_time:.2f} s · {LIVE_HZ:g} fps"
        self._shown = ("live", self.live_frames)
        self.live_frames += 1

    def _camera_for(self, scene: SceneModel) -> WristCamera:
        if self._camera is None or self._camera_key != scene.key:
            self.close()
            self._camera = WristCamera(copy.deepcopy(scene.model))  # edits its model's vis
            self._camera_key = scene.key
        return self._camera

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
