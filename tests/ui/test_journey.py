"""The first-use journey in Debian's chromium, on a fresh data dir, asserting what the page
shows at each step; a screenshot per step goes to the test's tmp dir (or to
$DEXFORCE_JOURNEY_DIR, which docs/screenshot.py uses to refresh docs/studio.png).

Record demo -> play and scrub -> annotate and reload -> Stage 2 -> coarse sweep ->
train tiny and evaluate -> bad input. Quick on two cores: a coarse sweep step, the
tiny model, few epochs and rollouts.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
from test_browser import CHROMIUM, gray
from ui_testlib import eventually

from studio_ui.app import standalone_studio

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
    pytest.mark.timeout(600),  # a guard: 3-4 min on two cores, more when they are shared
]
LAUNCH_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


class Journey:
    """The page, the studio behind it and the numbered screenshots."""

    def __init__(self, page, studio, out: Path) -> None:
        self.page, self.studio, self.out, self.n = page, studio, out, 0
        self.t0 = self.last = time.monotonic()
        self.times: list[str] = []

    def shot(self, name: str) -> Path:
        self.n += 1
        path = self.out / f"{self.n:02d}-{name}.png"
        self.mark(f"shooting {name}")
        close = self.page.locator("button.mantine-Notification-closeButton")  # "software WebGL"
        for _ in range(close.count()):
            close.first.click()
        self.page.screenshot(path=str(path), timeout=120_000)
        now = time.monotonic()
        self.mark(f"shot {name}")
        self.times.append(f"{name} {now - self.last:.1f} s")
        self.last = now
        return path

    def tab(self, name: str) -> None:
        self.page.get_by_role("tab", name=name).click()

    def button(self, name: str) -> None:
        self.page.get_by_role("button", name=name, exact=True).first.click()

    def field(self, label: str):
        """The input of the viser field labelled `label` (label -> text -> box -> row)."""
        label_el = self.page.locator("label").filter(has_text=label).first
        return label_el.locator("xpath=ancestor::*[3]").locator("input").first

    def choose(self, label: str, option: str) -> None:
        self.field(label).click()
        self.page.get_by_role("option", name=option, exact=True).click()

    def sees(self, text: str, timeout_s: float = 30.0) -> None:
        self.page.get_by_text(text).first.wait_for(state="visible", timeout=timeout_s * 1000)
        self.mark(f"saw {text!r}")

    def mark(self, what: str) -> None:
        print(f"{time.monotonic() - self.t0:7.1f} s  {what}", flush=True)


def test_first_use_journey(tmp_path):
    from playwright.sync_api import sync_playwright

    out = Path(os.environ.get("DEXFORCE_JOURNEY_DIR") or tmp_path / "journey")
    out.mkdir(parents=True, exist_ok=True)
    with standalone_studio(tmp_path / "data", max_workers=2) as studio, sync_playwright() as p:
        studio.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        studio.server.scene.configure_environment_map(hdri=None)  # quick software WebGL
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=LAUNCH_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1024, "height": 640})
            page.goto(f"http://127.0.0.1:{studio.server.get_port()}")
            j = Journey(page, studio, out)
            _first_page(j)
            _record_demo(j)
            _play_and_scrub(j)
            _annotate_and_reload(j)
            _stage2(j)
            _coarse_sweep(j)
            _train_and_evaluate(j)
            _bad_input(j)
        finally:
            browser.close()
            (out / "times.txt").write_text("\n".join(j.times) + "\n")
    print(f"journey screenshots in {out}: {', '.join(j.times)}")


def _first_page(j: Journey) -> None:
    j.mark("page open")
    j.page.wait_for_function(  # the hand's meshes are on screen
        "(window.__viserTestpoints?.rendererInfo?.render?.triangles ?? 0) > 10000",
        timeout=120_000,
    )
    j.mark("hand drawn")
    j.sees("Start here:")
    assert gray(j.page.locator("canvas").first.screenshot(timeout=120_000)).std() > 5.0
    assert j.studio.services.live.snapshot().task == "slide_cube"
    j.shot("first-page")


def _record_demo(j: Journey) -> None:
    j.tab("Live")
    j.button("Record demo")
    studio = j.studio
    j.mark("record demo clicked")
    pb = eventually(
        lambda: studio.playback if studio.mode == "recording" else None, timeout=60, what="demo"
    )
    j.mark("demo loaded")
    assert pb.primary.stage == "kinesthetic" and pb.primary.meta.success == "success"
    j.sees(f"{pb.primary.id}")
    j.sees("kinesthetic · success")  # the timeline names it with its label
    j.shot("demo-recorded")


def _play_and_scrub(j: Journey) -> None:
    studio, pb = j.studio, j.studio.playback
    j.page.get_by_role("button", name="▶ play / pause (K)").click()
    eventually(lambda: pb.t > 0.5, timeout=10, what="playing")
    j.page.locator("body").press("K")  # the hotkey pauses it again
    eventually(lambda: not pb.playing, timeout=5, what="paused by K")
    slider = j.page.get_by_role("slider").first  # the timeline's (the tabs' are unmounted)
    slider.focus()
    j.page.keyboard.press("End")
    eventually(lambda: pb.t == pytest.approx(pb.t_end), what="scrubbed to the end")

    def cursor_at_t() -> bool:  # the chart's cursor stroke sits at the time shown
        x, *cols = (np.asarray(c) for c in studio.timeline.chart.data)
        cursor = cols[studio.chart._cursor_col]  # noqa: SLF001
        return bool(np.any((cursor == 1.0) & np.isclose(x, pb.t)))

    eventually(cursor_at_t, what="the plot cursor at the scrubbed time")
    j.page.locator("body").press("J")  # one frame back with the hotkey
    eventually(lambda: pb.t < pb.t_end, what="a frame back")
    eventually(cursor_at_t, what="the cursor following")
    j.shot("scrubbed")


def _annotate_and_reload(j: Journey) -> None:
    demo = j.studio.playback.primary
    j.tab("Annotate")
    j.choose("Outcome", "partial")
    j.field("Notes").fill("first try")
    j.button("Save into recording")
    j.sees("Saved: partial")
    j.page.reload()
    j.page.wait_for_selector("canvas", timeout=60_000)
    j.tab("Annotate")
    assert j.field("Outcome").input_value(timeout=30_000) == "partial"
    assert j.field("Notes").input_value() == "first try"
    assert j.studio.services.store.info(demo.task, demo.id).label == "partial"
    j.shot("annotated")


def _stage2(j: Journey) -> None:
    studio = j.studio
    j.tab("k_f & Stage 2")
    j.button("Run Stage 2")
    pb = eventually(
        lambda: studio.playback if studio.playback.primary.stage == "replay" else None,
        timeout=90,
        what="the replay",
    )
    j.sees(f"Stage 2: {pb.primary.meta.success}")
    assert pb.companion is not None
    f = np.linalg.norm(pb.companion.arrays["f"][:, 0], axis=-1)
    studio.request_seek(float(pb.companion.t[int(np.argmax(f))]))  # the hardest press
    time.sleep(1.0)
    j.shot("stage2")


def _coarse_sweep(j: Journey) -> None:
    j.field("Sweep step (m/N)").fill("0.003")
    j.button("Sweep k_f")
    j.sees("Permissible k_f", timeout_s=120)
    chart = eventually(lambda: j.studio.tuning.sweep_chart, what="the sweep plot")
    assert chart.axes[1]["values"] == ("failure", "partial", "success")
    j.shot("sweep")


def _train_and_evaluate(j: Journey) -> None:
    panel = j.studio.training
    j.tab("Train")
    j.choose("Model size", "tiny")
    j.field("Epochs").fill("5")
    j.sees("≈")  # the estimate for the data at hand
    j.page.get_by_role("button", name="train", exact=True).click()
    job = eventually(lambda: panel.job, what="the training job")
    job = j.studio.services.jobs.wait(job.id, timeout=240)
    assert job.state == "succeeded", job.message
    eventually(lambda: panel.run_name.value == job.params["run"], what="the run offered")
    j.field("Rollouts").fill("2")
    j.button("Evaluate")
    j.sees("failure", timeout_s=120)  # the counts: success · partial · failure
    eventually(lambda: "**failure**" in panel.eval_result.content, timeout=120, what="counts")
    j.shot("evaluated")


def _bad_input(j: Journey) -> None:
    studio = j.studio
    j.tab("Live")
    j.field("Seed").fill("-5")
    j.sees("Seed: Input should be greater than or equal to 0")
    j.tab("k_f & Stage 2")
    j.field("k_f exact (m/N)").fill("1e6")
    j.sees("less than or equal to 0.05")
    assert studio.k_f == pytest.approx(0.0045)  # not coerced: the old value stays in use
    t = studio.playback.t
    kf_slider = j.page.locator("label").filter(has_text="k_f (m/N)").first
    kf_slider.locator("xpath=ancestor::*[3]").get_by_role("slider").focus()
    j.page.keyboard.press("ArrowLeft")
    eventually(lambda: studio.k_f == pytest.approx(0.0044), what="ArrowLeft moves k_f")
    time.sleep(0.5)
    assert studio.playback.t == t  # and not the timeline
    j.shot("bad-input")
