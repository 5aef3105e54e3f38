"""The wrist-camera image of the current frame, in a panel beside the 3D view.

Stage-2 replays (run with images) and rollouts carry /camera/wrist; the image nearest
the timeline's time is decoded (`RecordingReader.image_at`) only when that nearest
image changes, so playback at 4x decodes at most one image per drawn frame. The panel
is minimized while the recording has no images.
"""

from __future__ import annotations

import numpy as np
import viser

from studio_ui.tracks import Track

PLACEHOLDER = np.full((96, 128, 3), 40, dtype=np.uint8)
NO_IMAGE = ("", -1)


class WristPanel:
    """A floating panel with the wrist image and a caption."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.panel = server.gui.add_panel()
        with self.panel.add_tab("Wrist camera", viser.Icon.CAMERA):
            self.image = server.gui.add_image(PLACEHOLDER, format="jpeg")
            self.caption = server.gui.add_markdown("No wrist images in this recording.")
        self.panel.float(x=15, y=15, width=240)
        self.panel.minimize()
        self._shown: tuple[str, int] = NO_IMAGE

    def show(self, track: Track | None, t: float) -> None:
        """Show `track`'s image nearest `t` s (call in the frame's atomic block)."""
        if track is None or not track.has_images:
            if self._shown != NO_IMAGE:
                self.image.image = PLACEHOLDER
                self.caption.content = "No wrist images in this recording."
                self.panel.minimize()  # keep the 3D view clear
                self._shown = NO_IMAGE
            return
        image_t = track.arrays["image_t"]
        i = int(np.argmin(np.abs(image_t - t)))
        key = (track.name, i)
        if key == self._shown:
            return
        image = track.reader.image_at(float(image_t[i]))
        if self._shown == NO_IMAGE:
            self.panel.expand()
        if image is not None:
            self.image.image = image
            self.caption.content = f"t = {image_t[i]:.2f} s · {image.shape[1]}x{image.shape[0]}"
        self._shown = key
