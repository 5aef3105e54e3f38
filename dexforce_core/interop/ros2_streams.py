"""Per-topic sample buffers that resample a bag to the studio's frame times.

A `Stream` keeps one topic's messages by header stamp (the log time when the stamp is
zero), undecoded until a frame needs them, from the sample just before the oldest
frame still to be made; `at(t)` interpolates linearly between the two samples around
`t`. Stamps must not go backwards; an exact repeat is dropped (and counted). An
`ImageQueue` picks the image nearest a frame time within half a frame.

Times are integer nanoseconds of the bag's clock.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dexforce_core.errors import RecordingError


def backwards(topic: str, n: int, t_ns: int, last_ns: int) -> RecordingError:
    """The error for a stamp before the previous one of its topic."""
    return RecordingError(
        f"{topic}: header.stamp goes backwards at message {n}: {t_ns} ns after {last_ns} ns "
        f"({(last_ns - t_ns) / 1e6:.3f} ms earlier); the stamps of a topic must not decrease"
    )


@dataclass
class Sample:
    t_ns: int
    raw: bytes
    value: np.ndarray | None = None


class Stream:
    """One topic's samples; `decode(raw)` -> a float array (the same shape every time)."""

    def __init__(
        self, topic: str, decode: Callable[[bytes], np.ndarray], stamp: Callable[[bytes], int]
    ) -> None:
        self.topic = topic
        self._decode, self._stamp = decode, stamp
        self.samples: deque[Sample] = deque()
        self.count = 0
        self.zero_stamps = 0
        self.repeats = 0
        self.max_gap_ns = 0
        self.first_ns: int | None = None
        self._last_ns: int | None = None

    def push(self, log_ns: int, raw: bytes) -> None:
        """Add a message; RecordingError when its stamp is before the previous one."""
        t = self._stamp(raw)
        if t == 0:
            t = log_ns
            self.zero_stamps += 1
        last = self._last_ns
        if last is not None:
            if t < last:
                raise backwards(self.topic, self.count + 1, t, last)
            if t == last:
                self.repeats += 1
                return
            self.max_gap_ns = max(self.max_gap_ns, t - last)
        else:
            self.first_ns = t
        self._last_ns = t
        self.count += 1
        self.samples.append(Sample(t, raw))

    @property
    def newest_ns(self) -> int | None:
        return self._last_ns

    def value(self, sample: Sample) -> np.ndarray:
        if sample.value is None:
            sample.value = self._decode(sample.raw)
            sample.raw = b""  # decoded once; the bytes are no longer needed
        return sample.value

    def bracket(self, t_ns: int) -> tuple[Sample, Sample]:
        """The samples a <= t <= b around `t_ns` (a is b when a sample sits at t)."""
        s = self.samples
        for i in range(len(s)):
            if s[i].t_ns >= t_ns:
                if s[i].t_ns == t_ns or i == 0:
                    return s[i], s[i]
                return s[i - 1], s[i]
        raise RecordingError(f"{self.topic}: no sample at or after {t_ns} ns yet")

    def at(self, t_ns: int) -> np.ndarray:
        """The value at `t_ns`, linear between the samples around it."""
        a, b = self.bracket(t_ns)
        va = self.value(a)
        if a is b:
            return va
        w = (t_ns - a.t_ns) / (b.t_ns - a.t_ns)
        return va + w * (self.value(b) - va)

    def slope(self, t_ns: int) -> np.ndarray:
        """Rate of change at `t_ns`, per second: the slope of the segment around it."""
        a, b = self.bracket(t_ns)
        if a is b:
            s = self.samples
            i = next(k for k in range(len(s)) if s[k] is a)
            if i == 0:
                if len(s) == 1:
                    return np.zeros_like(self.value(a))
                a, b = s[0], s[1]
            else:
                a, b = s[i - 1], s[i]
        return (self.value(b) - self.value(a)) / ((b.t_ns - a.t_ns) / 1e9)

    def gap_at(self, t_ns: int) -> int:
        """ns between the samples around `t_ns` (0 when one sits at t)."""
        a, b = self.bracket(t_ns)
        return b.t_ns - a.t_ns

    def trim(self, t_ns: int) -> None:
        """Drop samples no frame at or after `t_ns` needs (keep the last one before it)."""
        s = self.samples
        while len(s) >= 2 and s[1].t_ns <= t_ns:
            s.popleft()

    def mean(self, t0_ns: int, t1_ns: int) -> np.ndarray | None:
        """Mean value of the samples with stamps in [t0, t1], or None when there are none."""
        values = [self.value(x) for x in self.samples if t0_ns <= x.t_ns <= t1_ns]
        return np.mean(values, axis=0) if values else None


class ImageQueue:
    """Compressed images by stamp; `pick(t)` decides the image of frame time t."""

    def __init__(self, topic: str, stamp: Callable[[bytes], int], half_ns: int) -> None:
        self.topic = topic
        self._stamp = stamp
        self.half_ns = half_ns
        self.items: deque[tuple[int, bytes]] = deque()
        self.count = 0
        self.zero_stamps = 0
        self.ended = False

    def push(self, log_ns: int, raw: bytes) -> None:
        t = self._stamp(raw)
        if t == 0:
            t, self.zero_stamps = log_ns, self.zero_stamps + 1
        if self.items and t <= self.items[-1][0]:
            if t == self.items[-1][0]:
                return
            raise backwards(self.topic, self.count + 1, t, self.items[-1][0])
        self.count += 1
        self.items.append((t, raw))

    def ready(self, t_ns: int, clock_ns: int, lag_ns: int) -> bool:
        """Whether frame time `t_ns` can be decided: an image after its window has come,
        the bag's log clock is `lag_ns` past the window, or the topic ended."""
        end = t_ns + self.half_ns
        newest = self.items[-1][0] if self.items else None
        return self.ended or (newest is not None and newest > end) or clock_ns > end + lag_ns

    def pick(self, t_ns: int) -> bytes | None:
        """The raw message nearest `t_ns` within half a frame (None if there is none);
        drops the images no later frame can use."""
        while self.items and self.items[0][0] < t_ns - self.half_ns:
            self.items.popleft()
        best = None
        for t, raw in self.items:
            if t > t_ns + self.half_ns:
                break
            if best is None or abs(t - t_ns) < abs(best[0] - t_ns):
                best = (t, raw)
        return None if best is None else best[1]
