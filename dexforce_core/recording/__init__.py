"""MCAP recordings of demonstrations, replays and rollouts (the recording contract).

A recording is one self-contained MCAP file: per-frame topics (/hand/fingertips,
/hand/joints, /hand/targets, /operator, /objects), Foxglove views (/tf, /scene,
/camera/wrist, /events), a `dexforce` metadata record and the scene MJCF. See `topics`
for the contract, `RecordingWriter` / `RecordingReader` for the API, `salvage` for
crash recovery and `annotate` for labelling.
"""

from dexforce_core.recording.annotate import annotate
from dexforce_core.recording.events import Annotation
from dexforce_core.recording.frame import Frame
from dexforce_core.recording.meta import OUTCOMES, STAGES, RecordingMeta
from dexforce_core.recording.paths import recording_id_from_path
from dexforce_core.recording.reader import RecordingReader, read_meta
from dexforce_core.recording.salvage import salvage, salvage_dir
from dexforce_core.recording.writer import RecordingWriter

__all__ = [
    "OUTCOMES",
    "STAGES",
    "Annotation",
    "Frame",
    "RecordingMeta",
    "RecordingReader",
    "RecordingWriter",
    "annotate",
    "read_meta",
    "recording_id_from_path",
    "salvage",
    "salvage_dir",
]
