"""`Annotation`: a labelled time range, stored as a `foxglove.Event` on /events.

The Event's metadata holds the keys `label`, `notes` and `kind`; `kind` says what the
event is: "annotation" (a user's), "outcome" (the success label over the whole
recording) or "trim" (the range a consumer should keep).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from dexforce_core.errors import ConfigError
from dexforce_core.validate import finite_float

EVENT_KINDS: tuple[str, ...] = ("annotation", "outcome", "trim")


@dataclass(frozen=True)
class Annotation:
    """A labelled time range [t0, t1] in sim seconds; validated on construction."""

    t0: float
    t1: float
    label: str
    notes: str = ""
    kind: str = "annotation"

    def __post_init__(self) -> None:
        t0 = finite_float("annotation t0", self.t0, lo=0.0)
        t1 = finite_float("annotation t1", self.t1, lo=t0)
        object.__setattr__(self, "t0", t0)
        object.__setattr__(self, "t1", t1)
        for name in ("label", "notes", "kind"):
            if not isinstance(getattr(self, name), str):
                raise ConfigError(f"annotation {name} must be a string")
        if not self.label:
            raise ConfigError("annotation label must be a non-empty string")
        if self.kind not in EVENT_KINDS:
            raise ConfigError(
                f"unknown event kind {self.kind!r}; allowed: {', '.join(EVENT_KINDS)}"
            )

    @property
    def log_time_ns(self) -> int:
        """MCAP log time of the event: its start, in integer ns."""
        return to_ns(self.t0)

    def to_message(self) -> bytes:
        """The `foxglove.Event` JSON message. The exact float times ride in the metadata."""
        meta = {"label": self.label, "notes": self.notes, "kind": self.kind}
        meta["t0"], meta["t1"] = repr(self.t0), repr(self.t1)
        msg = {
            "start_time": stamp(to_ns(self.t0)),
            "end_time": stamp(to_ns(self.t1)),
            "metadata": [{"key": k, "value": v} for k, v in meta.items()],
        }
        return json.dumps(msg, separators=(",", ":")).encode()

    @classmethod
    def from_message(cls, data: bytes) -> Annotation:
        """Inverse of `to_message`; also reads Events written by other tools (times from stamps)."""
        msg = json.loads(data)
        meta = {kv["key"]: kv["value"] for kv in msg.get("metadata", [])}
        t0 = float(meta["t0"]) if "t0" in meta else from_stamp(msg["start_time"])
        t1 = float(meta["t1"]) if "t1" in meta else from_stamp(msg["end_time"])
        kind = meta.get("kind", "annotation")
        return cls(t0, t1, meta.get("label", "event"), meta.get("notes", ""), kind)


def to_ns(t: float) -> int:
    """Sim time in s -> MCAP timestamp in integer ns (rounded, so 0.3 s -> 300000000)."""
    return round(t * 1e9)


def stamp(t_ns: int) -> dict[str, int]:
    """Foxglove time {sec, nsec} of an integer-ns timestamp."""
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def from_stamp(value: dict) -> float:
    """Seconds of a Foxglove time {sec, nsec}."""
    return int(value["sec"]) + int(value["nsec"]) * 1e-9
