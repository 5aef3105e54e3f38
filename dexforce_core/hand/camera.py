"""The wrist camera: RGB frames rendered headless (MUJOCO_GL=egl) from the palm-fixed camera."""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.errors import ConfigError

SIZES = (128, 256)


class WristCamera:
    """Renders the `wrist` camera at size x size RGB (uint8, (H, W, 3)); shadows off.

    Use as a context manager, or call `close()`: it owns a GL context.
    """

    def __init__(self, model: mujoco.MjModel, size: int = 128):
        if size not in SIZES:
            raise ConfigError(f"wrist image size must be 128 or 256 pixels, got {size!r}")
        model.vis.quality.shadowsize = 0
        self.size = size
        self._renderer = mujoco.Renderer(model, size, size)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._camera = model.camera("wrist").id

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> WristCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
