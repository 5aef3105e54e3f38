"""The page in a real browser: Debian's chromium driven by Playwright (software WebGL)."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from ui_testlib import DEMO, TASK, drawn, eventually

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason="needs Debian's chromium at /usr/bin/chromium (apt-get install chromium)",
    ),
]
PANELS = ("Recordings", "Live", "k_f & Stage 2", "Annotate", "Train", "Timeline", "Wrist camera")


def gray(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.float64)


def test_page_shows_the_scene_panels_and_follows_the_timeline(studio, tmp_path):
    from playwright.sync_api import sync_playwright

    pb = studio.load_recording(TASK, DEMO)
    eventually(lambda: drawn(studio, DEMO), what="the recording drawn")
    # Software WebGL on two cores: skip shadows and image-based lighting to keep it quick.
    studio.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    studio.server.scene.configure_environment_map(hdri=None)
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM),
            headless=True,
            args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
        )
        try:
            page = browser.new_page(viewport={"width": 1024, "height": 640})
            page.goto(f"http://127.0.0.1:{studio.server.get_port()}")
            page.wait_for_function(  # the hand's meshes are on screen
                "(window.__viserTestpoints?.rendererInfo?.render?.triangles ?? 0) > 10000",
                timeout=90_000,
            )
            canvas = page.locator("canvas").first
            before = gray(canvas.screenshot(timeout=90_000))
            assert before.std() > 5.0, "the 3D view is blank"
            for name in PANELS:
                assert page.get_by_text(name, exact=True).first.is_visible(), name
            (tmp_path / "page.png").write_bytes(page.screenshot())

            slider = page.get_by_role("slider").first  # the timeline's (other tabs are closed)
            slider.focus()
            page.keyboard.press("End")
            eventually(lambda: pb.t == pytest.approx(pb.t_end), what="the studio at the end")
            time.sleep(1.0)  # a rendered frame or two
            after = gray(canvas.screenshot(timeout=60_000))
            changed = np.abs(after - before) > 20
            assert changed.mean() > 0.002, "the scene did not change when the timeline moved"
        finally:
            browser.close()


def test_api_docs_render_offline(tmp_path):
    """/docs and /redoc draw the API in chromium with every request outside loopback refused."""
    import socket
    import threading

    import uvicorn
    from playwright.sync_api import sync_playwright

    from server.app import create_app
    from server.settings import Settings

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app = create_app(Settings(data_dir=tmp_path, max_workers=1))
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    eventually(lambda: server.started, timeout=30, what="the API server")
    outside: list[str] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
            page = browser.new_page()

            def only_loopback(route) -> None:
                if route.request.url.startswith(f"http://127.0.0.1:{port}/"):
                    route.continue_()
                else:  # no internet here: what a CDN asset would meet
                    outside.append(route.request.url)
                    route.abort()

            page.route("**/*", only_loopback)
            page.goto(f"http://127.0.0.1:{port}/docs")
            page.locator(".opblock").first.wait_for(timeout=60_000)
            assert page.locator(".opblock").count() >= 10  # the operations are drawn
            assert page.get_by_text("/api/jobs").first.is_visible()
            page.goto(f"http://127.0.0.1:{port}/redoc")
            page.get_by_text("DexForce Studio API").first.wait_for(timeout=60_000)
            assert page.get_by_text("live", exact=True).first.is_visible()
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    # ReDoc's bundle links its "powered by" logo from its CDN: a decorative image, absent
    # offline; everything the pages need came from the app.
    assert [u for u in outside if not u.endswith("/redoc/logo-mini.svg")] == []
