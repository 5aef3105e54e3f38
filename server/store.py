"""`RecordingStore`: the recordings under `<data_dir>/<task>/<id>.mcap`, by name.

What REST routes and the studio UI both call: list (filtered, metadata cached by file
mtime), metadata, download path, upload, delete, annotate, decimated frames and
force-informed targets. Every name is validated and every path confined to the data dir
(`server.paths`). Uploads go to `<data_dir>/.tmp`, are validated as recordings
(`RecordingReader(validate=True)`: CRCs, contract, schemas) and only then linked into
place; on any failure the temp file is deleted.
"""

from __future__ import annotations

import builtins  # `list` is also a method here
import logging
import os
import shutil
import threading
import uuid
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from dexforce_core.control import force_informed_targets
from dexforce_core.errors import ConfigError, DexForceError, RecordingError
from dexforce_core.fidelity import Forces, replay_fidelity
from dexforce_core.kinds import OutcomeLabel
from dexforce_core.recording import (
    Annotation,
    RecordingMeta,
    RecordingReader,
    annotate,
    catalog,
    salvage_dir,
)
from dexforce_core.recording.paths import (
    SUFFIX,
    recording_file,
    recording_id_from_path,
    task_files,
)
from dexforce_core.validate import check_int, finite_float
from server.paths import (
    POLICIES_DIR,
    TMP_DIR,
    check_name,
    confine,
    existing_recording,
    recording_path,
)

log = logging.getLogger(__name__)

LABELS = catalog.LABELS
FRAME_KEYS = ("x_o", "f", "moment", "contact", "targets", "operator")
MAX_POINTS = 10_000


def seconds(t: float) -> float:
    """A duration as reported: to the microsecond (sim time summed over physics steps
    reads 59.999999999986514 for 60 s)."""
    return round(float(t), 6)


class ConflictError(DexForceError):
    """The request would overwrite something that exists."""


@dataclass(frozen=True)
class RecordingInfo:
    """A stored recording as listed: its name, metadata and file facts."""

    task: str
    id: str
    meta: RecordingMeta
    n_frames: int
    duration: float
    size_bytes: int
    mtime: float
    has_images: bool

    @property
    def label(self) -> str:
        return catalog.label_of(self.meta)


class RecordingStore:
    """Recordings of one data dir; thread-safe (routes run in a thread pool)."""

    def __init__(self, data_dir: Path, open_readers: int = 8) -> None:
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.tmp_dir = self.data_dir / TMP_DIR
        self._lock = threading.Lock()
        self._infos: dict[Path, tuple[tuple[int, int], RecordingInfo]] = {}
        self._readers: OrderedDict[tuple[Path, int], RecordingReader] = OrderedDict()
        self._max_readers = open_readers

    # -- start-up ----------------------------------------------------------------------

    def recover(self) -> list[Path]:
        """Delete leftover upload temp files and salvage `.partial` recordings."""
        shutil.rmtree(self.tmp_dir, ignore_errors=True)
        return salvage_dir(self.data_dir)

    # -- reading -----------------------------------------------------------------------

    def list(
        self, task: str | None = None, stage: str | None = None, label: str | None = None
    ) -> list[RecordingInfo]:
        """Recordings matching every given filter, sorted by task then id.

        `label` is an outcome (success/partial/failure) or "unlabelled". Unreadable
        files are skipped (and logged).
        """
        catalog.check_filters(stage, label)
        out = []
        for path in self._files(task):
            try:
                info = self._info(path)
            except RecordingError as exc:
                log.warning("skipping unreadable recording: %s", exc)
                continue
            if catalog.matches(info.meta, stage, label):
                out.append(info)
        return out

    def info(self, task: str, rec_id: str) -> RecordingInfo:
        """One recording's listing entry; NotFoundError / RecordingError."""
        return self._info(existing_recording(self.data_dir, task, rec_id))

    def path(self, task: str, rec_id: str) -> Path:
        """The file of an existing recording (for download); NotFoundError otherwise."""
        return existing_recording(self.data_dir, task, rec_id)

    def paths(self, task: str, stage: str) -> builtins.list[Path]:
        """Paths of the recordings of `task` in `stage` (what training reads)."""
        return [
            recording_file(self.data_dir, i.task, i.id) for i in self.list(task=task, stage=stage)
        ]

    def reader(self, task: str, rec_id: str) -> RecordingReader:
        """A shared, cached reader of the recording (do not close it)."""
        path = existing_recording(self.data_dir, task, rec_id)
        key = (path, path.stat().st_mtime_ns)
        with self._lock:
            rec = self._readers.get(key)
            if rec is not None:
                self._readers.move_to_end(key)
                return rec
        rec = RecordingReader(path)
        with self._lock:
            self._readers[key] = rec
            while len(self._readers) > self._max_readers:
                # Dropped, not closed: another request may still be reading it; the
                # file closes when the last reference goes.
                self._readers.popitem(last=False)
        return rec

    def frames(
        self,
        task: str,
        rec_id: str,
        t0: float | None = None,
        t1: float | None = None,
        max_points: int = 1000,
    ) -> dict[str, Any]:
        """Arrays of the frames in [t0, t1] s, evenly decimated to at most `max_points`.

        Returns {"fingers", "t" (N,), "x_o", "f", "moment" (N, n, 3), "contact" (N, n),
        and "targets", "operator" (N, n, 3) when recorded} as numpy arrays.
        """
        rec = self.reader(task, rec_id)
        arrays = rec.arrays()
        idx = _window(arrays["t"], t0, t1, max_points)
        out: dict[str, Any] = {"fingers": list(rec.meta.fingers), "t": arrays["t"][idx]}
        out.update({k: arrays[k][idx] for k in FRAME_KEYS if k in arrays})
        return out

    def targets(
        self,
        task: str,
        rec_id: str,
        k_f: float,
        t0: float | None = None,
        t1: float | None = None,
        max_points: int = 1000,
    ) -> dict[str, Any]:
        """Force-informed targets x_f = x_o + k_f f (m, world; (N, n, 3)) over the window."""
        rec = self.reader(task, rec_id)
        arrays = rec.arrays()
        idx = _window(arrays["t"], t0, t1, max_points)
        x_f = force_informed_targets(arrays["x_o"][idx], arrays["f"][idx], k_f)
        return {
            "fingers": list(rec.meta.fingers),
            "k_f": float(k_f),
            "t": arrays["t"][idx],
            "targets": x_f,
        }

    def fidelity(self, task: str, rec_id: str) -> dict[str, Any] | None:
        """A replay's force fidelity against the demo its `source_id` names, in this
        store (`dexforce_core.fidelity.replay_fidelity`); None for other recordings."""
        meta = self.info(task, rec_id).meta

        def pair() -> tuple[Forces, Forces]:
            demo, replay = self.reader(task, meta.source_id or ""), self.reader(task, rec_id)
            return (
                Forces.of(demo.arrays(), demo.meta.fingers),
                Forces.of(replay.arrays(), replay.meta.fingers),
            )

        return replay_fidelity(meta, pair)

    # -- changing ----------------------------------------------------------------------

    @contextmanager
    def upload(self) -> Iterator[Upload]:
        """A temp file in `<data_dir>/.tmp` to stream an upload into, then `commit`.

        The temp file is removed when the block ends, committed or not.
        """
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        tmp = self.tmp_dir / f"upload-{uuid.uuid4().hex}.part"
        try:
            with open(tmp, "xb") as fh:
                yield Upload(self, tmp, fh)
        finally:
            tmp.unlink(missing_ok=True)

    def delete(self, task: str, rec_id: str) -> None:
        path = existing_recording(self.data_dir, task, rec_id)
        path.unlink()
        self._forget(path)

    def annotate(
        self,
        task: str,
        rec_id: str,
        success: OutcomeLabel | None = None,
        notes: str | None = None,
        trim: tuple[float, float] | None = None,
        events: Sequence[Annotation] = (),
    ) -> RecordingInfo:
        """Write labels into the recording (atomic rewrite) and return its new entry."""
        path = existing_recording(self.data_dir, task, rec_id)
        annotate(path, success=success, notes=notes, trim=trim, events=events)
        self._forget(path)
        return self.info(task, rec_id)

    # -- internals ---------------------------------------------------------------------

    def _files(self, task: str | None) -> builtins.list[Path]:
        if task is not None:
            folders = [self.data_dir / check_name("task", task)]
        else:
            folders = [
                p
                for p in sorted(self.data_dir.iterdir())
                if not p.name.startswith(".") and p.name != POLICIES_DIR
            ]
        files = []
        for folder in folders:
            if folder.is_dir() and _inside(self.data_dir, folder):
                files += [
                    p for p in task_files(self.data_dir, folder.name) if _inside(self.data_dir, p)
                ]
        return files

    def _info(self, path: Path) -> RecordingInfo:
        try:
            st = path.stat()
            stamp = (st.st_mtime_ns, st.st_size)
            with self._lock:
                cached = self._infos.get(path)
            if cached is not None and cached[0] == stamp:
                return cached[1]
            with RecordingReader(path) as rec:
                t = rec.times
                info = RecordingInfo(
                    task=path.parent.name,
                    id=recording_id_from_path(path),
                    meta=rec.meta,
                    n_frames=len(t),
                    duration=seconds(t[-1] - t[0]) if len(t) else 0.0,
                    size_bytes=st.st_size,
                    mtime=st.st_mtime,
                    has_images=rec.has_images,
                )
        except (DexForceError, OSError) as exc:
            raise RecordingError(f"{path.parent.name}/{path.name}: {exc}") from exc
        with self._lock:
            self._infos[path] = (stamp, info)
        return info

    def _forget(self, path: Path) -> None:
        with self._lock:
            self._infos.pop(path, None)
            for key in [k for k in self._readers if k[0] == path]:
                self._readers.pop(key)  # not closed, as in `reader`


class Upload:
    """An upload in progress (see `RecordingStore.upload`)."""

    def __init__(self, store: RecordingStore, tmp: Path, fh: BinaryIO) -> None:
        self.store, self.tmp, self.file = store, tmp, fh

    def commit(self, rec_id: str | None = None, filename: str | None = None) -> RecordingInfo:
        """Validate the uploaded file and move it to `<task>/<id>.mcap`.

        The id is `rec_id`, else the uploaded file's name if it is a valid, free id,
        else a new one. Raises RecordingError/ConfigError (422) when the file is not a
        valid recording, ConflictError (409) when `rec_id` is taken.
        """
        self.file.flush()
        os.fsync(self.file.fileno())
        with RecordingReader(self.tmp, validate=True) as rec:
            task = check_name("task in the recording's metadata", rec.meta.task)
        if rec_id is not None:
            check_name("recording id", rec_id)
        dest = self._destination(task, rec_id, filename)
        dest.parent.mkdir(parents=True, exist_ok=True)
        taken = ConflictError(f"recording {task}/{dest.stem} exists; delete it or pick another id")
        try:
            os.link(self.tmp, dest)  # atomic, and never replaces an existing file
        except FileExistsError:
            raise taken from None
        except OSError:  # a file system without hard links: check, then rename
            if dest.exists():
                raise taken from None
            os.replace(self.tmp, dest)
        log.info("imported upload as %s/%s", task, dest.stem)
        return self.store.info(task, dest.stem)

    def _destination(self, task: str, rec_id: str | None, filename: str | None) -> Path:
        if rec_id is not None:
            return recording_path(self.store.data_dir, task, rec_id)
        stem = Path(filename or "").name.removesuffix(SUFFIX)
        try:
            dest = recording_path(self.store.data_dir, task, stem)
            if not dest.exists():
                return dest
        except DexForceError:
            pass
        return recording_path(self.store.data_dir, task, f"upload-{uuid.uuid4().hex[:12]}")


def _inside(root: Path, path: Path) -> bool:
    try:
        confine(root, path)
    except DexForceError:
        return False
    return True


def _window(t: np.ndarray, t0: float | None, t1: float | None, max_points: int) -> np.ndarray:
    """Indices of the frames with t0 <= t <= t1, evenly thinned to at most max_points."""
    lo = -np.inf if t0 is None else finite_float("t0", t0)
    hi = np.inf if t1 is None else finite_float("t1", t1)
    if hi < lo:
        raise ConfigError(f"t1={hi} must be >= t0={lo}")
    check_int("max_points", max_points, lo=1, hi=MAX_POINTS)
    idx = np.flatnonzero((t >= lo) & (t <= hi))
    if len(idx) > max_points:
        idx = idx[np.unique(np.linspace(0, len(idx) - 1, max_points).round().astype(int))]
    return idx
