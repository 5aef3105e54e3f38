"""The Recordings tab's Export: the filtered recordings become a dataset job (real workers)."""

from __future__ import annotations

import zarr
from ui_testlib import DEMO, TASK, eventually


def test_export_the_filtered_recordings_as_zarr(studio, probe, data_dir):
    panel = studio.export
    probe.set_gui(studio.recordings.stage, "kinesthetic")
    probe.set_gui(panel.format, "zarr")
    probe.set_gui(panel.action, "observed")
    probe.set_gui(panel.images, False)
    probe.set_gui(panel.name, "ui-demo")
    eventually(lambda: panel.name.value == "ui-demo" and not panel.images.value, what="form")
    eventually(lambda: studio.recordings.shown(), what="the filter")
    probe.click(panel.button)
    done = eventually(
        lambda: panel.job if panel.job is not None and panel.job.done else None,
        timeout=60,
        what="the export job",
    )
    assert done.state == "succeeded", done.message
    assert done.params["recordings"] == [{"task": TASK, "id": DEMO}]
    eventually(lambda: "exports/ui-demo.zarr" in panel.result.content, what="the result line")
    root = zarr.open_group(str(data_dir / "exports/ui-demo.zarr"), mode="r")
    assert root.attrs["recordings"] == [DEMO] and "img" not in root["data"]
    assert panel.progress.bar.value == 100.0


def test_refusals_show_why(studio, probe):
    panel = studio.export
    probe.set_gui(studio.recordings.stage, "rollout")
    eventually(lambda: studio.recordings.stage.value == "rollout", what="the filter")
    probe.click(panel.button)
    eventually(lambda: "no recordings match" in panel.progress.status.content, what="refusal")
    probe.set_gui(studio.recordings.stage, "kinesthetic")
    eventually(lambda: studio.recordings.shown(), what="the filter")
    probe.click(panel.button)  # x_f actions of a demo that has no targets: the job says so
    eventually(lambda: panel.job is not None and panel.job.done, timeout=60, what="the failed job")
    eventually(
        lambda: "without force-informed targets" in panel.progress.status.content, what="why"
    )
    assert DEMO in panel.progress.status.content
