"""`annotate`: label a finished recording (outcome, notes, trim range, events) safely.

The recording is rewritten to a temp file in the same folder, fsynced and renamed over
the original (`os.replace`); a crash or error at any point leaves the original intact.
Labels persist in the metadata (`success`, `extra["notes"]`, `extra["trim"]`) and as
/events: an "outcome" event over the whole recording, a "trim" event over the range to
keep (nothing is cut: consumers read `RecordingReader.trim`), plus the given events.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path

from dexforce_core.errors import ConfigError, DexForceError, RecordingError
from dexforce_core.kinds import OutcomeLabel
from dexforce_core.recording import topics as tp
from dexforce_core.recording.events import Annotation
from dexforce_core.recording.meta import RecordingMeta
from dexforce_core.recording.reader import RecordingReader
from dexforce_core.recording.rewrite import replace_atomically, write_recording
from dexforce_core.validate import finite_float

_DERIVED_KINDS = ("outcome", "trim")


def annotate(
    path: Path | str,
    *,
    success: OutcomeLabel | None = None,
    notes: str | None = None,
    trim: Sequence[float] | None = None,
    events: Iterable[Annotation] = (),
) -> None:
    """Rewrite `path` with new labels; None leaves a label as it is.

    Args:
        success: outcome label ("success", "partial", "failure").
        notes: free text about the outcome.
        trim: (t0, t1) s, the part of the recording consumers should keep.
        events: more `Annotation`s to add to /events.

    Raises:
        ConfigError: invalid label, trim or event.
        RecordingError: the recording cannot be read or rewritten (it is left unchanged).
    """
    path = Path(path)
    events = list(events)
    if not all(isinstance(e, Annotation) for e in events):
        raise ConfigError("events must be Annotation objects")
    if notes is not None and not isinstance(notes, str):
        raise ConfigError(f"notes must be a string, got {type(notes).__name__}")
    trim_range = None if trim is None else _check_trim(trim)
    with RecordingReader(path) as rec:
        extra = dict(rec.meta.extra)
        if notes is not None:
            extra["notes"] = notes
        if trim_range is not None:
            extra["trim"] = list(trim_range)
        meta = replace(
            rec.meta, success=rec.meta.success if success is None else success, extra=extra
        )
        arrays = rec.arrays()
        t_span = (float(arrays["t"][0]), float(arrays["t"][-1]))
        kept = [e for e in rec.events() if e.kind not in _DERIVED_KINDS]
        all_events = sorted([*kept, *_derived_events(meta, t_span), *events], key=lambda e: e.t0)
        copied = (m for m in rec.messages() if m[0] != tp.EVENTS)  # streamed, not held
        added = [(tp.EVENTS, e.log_time_ns, e.to_message()) for e in all_events]
        messages = itertools.chain(copied, added)
        assets = rec.scene_assets()

        def write(tmp: Path) -> None:
            write_recording(
                tmp,
                meta,
                rec.joint_names,
                rec.scene_xml,
                messages,
                dict(arrays),
                scene_assets=assets,
            )

        try:
            replace_atomically(path, write)
        except DexForceError:
            raise
        except OSError as exc:
            raise RecordingError(
                f"{path}: cannot annotate ({exc}); the recording is unchanged"
            ) from exc


def _derived_events(meta: RecordingMeta, t_span: tuple[float, float]) -> list[Annotation]:
    out = []
    if meta.success is not None:
        notes = str(meta.extra.get("notes", ""))
        out.append(Annotation(*t_span, label=meta.success, notes=notes, kind="outcome"))
    if "trim" in meta.extra:
        t0, t1 = meta.extra["trim"]
        out.append(Annotation(t0, t1, label="trim", kind="trim"))
    return out


def _check_trim(trim: Sequence[float]) -> tuple[float, float]:
    if isinstance(trim, str) or len(trim) != 2:
        raise ConfigError(f"trim must be (t0, t1) in seconds, got {trim!r}")
    t0 = finite_float("trim t0", trim[0], lo=0.0)
    return t0, finite_float("trim t1", trim[1], lo=t0)
