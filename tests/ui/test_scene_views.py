"""What the 3D view makes visible: labelled force arrows and targets with their scale,
camera presets on the contact, and the live wrist camera."""

from __future__ import annotations

import numpy as np
from ui_testlib import DEMO, TASK, drawn, eventually

from studio_ui.scene import CAMERA_PRESETS, FORCE_M_PER_N, camera_pose


def test_forces_and_targets_are_labelled_with_the_arrow_scale(studio):
    pb = studio.load_recording(TASK, DEMO)
    eventually(lambda: drawn(studio, DEMO), what="the recording drawn")
    f = pb.primary.arrays["f"][:, 0]
    i = int(np.argmax(np.linalg.norm(f, axis=-1)))
    studio.request_seek(float(pb.primary.t[i]))
    scene = studio.scene
    label = scene.force_labels["ff"]
    eventually(lambda: label.visible and label.text == f"{np.linalg.norm(f[i]):.2f} N", what="|f|")
    tail = pb.primary.arrays["x_o"][i, 0] - FORCE_M_PER_N * f[i]  # the arrow starts there
    np.testing.assert_allclose(label.position, tail, atol=1e-6)
    assert scene.target_labels["ff"].visible and scene.target_labels["ff"].text == "x_f"
    assert np.linalg.norm(FORCE_M_PER_N * f[i]) > 0.02  # a press sticks out of the finger
    assert f"{FORCE_M_PER_N * 100:g} cm per N" in scene.legend.content


def test_camera_presets_look_at_the_fingertips(studio, probe):
    studio.load_recording(TASK, DEMO)
    eventually(lambda: drawn(studio, DEMO), what="the recording drawn")
    tips = studio.scene.tips["ff"].position
    client = next(iter(studio.server.get_clients().values()))
    for preset in CAMERA_PRESETS:
        probe.set_gui(studio.scene.camera_buttons, preset)
        position, look_at = camera_pose(preset, np.array([tips]))
        eventually(
            lambda p=position: np.allclose(client.camera.position, p, atol=1e-6), what=preset
        )
        assert np.linalg.norm(np.array(look_at) - tips) < 0.08  # aimed at the contact
    top, _ = camera_pose("top", np.array([tips]))
    assert top[2] - tips[2] > 0.2


def test_the_live_wrist_view_is_shown_and_the_panel_stays_open(studio):
    live = studio.services.live
    eventually(lambda: live.snapshot().task == "slide_cube", what="the ready scene")
    live.play()
    wrist = studio.wrist
    eventually(lambda: wrist.live_frames >= 2, timeout=15, what="two live wrist images")
    assert "live" in wrist.caption.content
    image = np.asarray(wrist.image.image)
    assert image.shape == (128, 128, 3) and image.std() > 5.0  # a rendered view, not a blank
    live.pause()
    studio.load_recording(TASK, DEMO)
    eventually(lambda: "No wrist images" in wrist.caption.content, what="says why")
    assert "with wrist images" in wrist.caption.content
