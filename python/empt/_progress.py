"""The one text progress bar of empt (``simulate(progress=True)``, ``sweep(progress=True)``)."""

from __future__ import annotations

import math
import sys
import time
from typing import Optional

__all__ = ["ProgressBar"]


class ProgressBar:
    """Text progress bar on stderr: percent, rate, elapsed time and ETA.

    Parameters
    ----------
    total : float
        Amount of work: simulated seconds of a run, or runs of a sweep.
    unit : str
        Unit of ``total``; the rate is shown in ``unit/s`` (``s/s``: simulated seconds per second).
    label : str
        Text before the bar.
    done : float
        Work already done before this bar started (a resumed sweep); not counted in the rate.
    count : bool
        Also show ``done/total unit`` (for whole items such as runs).
    stream : file, optional
        Where to write (default ``sys.stderr``).
    width : int
        Bar width in characters.
    min_interval : float
        Minimum wall time (s) between redraws.

    ``bar(fraction)`` reports the completed fraction (the core's progress callback);
    ``bar.update(done)`` the amount done. ``close()`` ends the line.
    """

    def __init__(self, total: float, *, unit: str = "s", label: str = "simulating",
                 done: float = 0.0, count: bool = False, stream=None, width: int = 30,
                 min_interval: float = 0.2):
        self.total = float(total)
        self.unit = unit
        self.label = label
        self.count = count
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.min_interval = min_interval
        self.start = time.perf_counter()
        self.start_done = float(done)
        self.done = float(done)
        self._last = -math.inf
        self.closed = False

    @property
    def duration(self) -> float:
        """``total`` (the simulated time of a run)."""
        return self.total

    def __call__(self, fraction: float) -> None:
        self.update(min(max(float(fraction), 0.0), 1.0) * self.total)

    def update(self, done: float, force: bool = False) -> None:
        self.done = min(max(float(done), 0.0), self.total) if self.total > 0 else float(done)
        now = time.perf_counter()
        if not force and now - self._last < self.min_interval and self.done < self.total:
            return
        self._last = now
        self.stream.write("\r" + self.line(now))
        self.stream.flush()

    def line(self, now: Optional[float] = None) -> str:
        """The bar as a string (without carriage return)."""
        now = time.perf_counter() if now is None else now
        f = self.done / self.total if self.total > 0 else 1.0
        elapsed = max(now - self.start, 1e-9)
        filled = int(round(f * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        rate = (self.done - self.start_done) / elapsed
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        counted = f"{self.done:.0f}/{self.total:.0f} {self.unit}  " if self.count else ""
        return (f"{self.label} [{bar}] {100 * f:5.1f}%  {counted}{rate:.3g} {self.unit}/s  "
                f"elapsed {_hms(elapsed)}  ETA {_hms(eta)}")

    def close(self) -> None:
        """Draw the final state and end the line (if anything was drawn)."""
        if not self.closed:
            self.closed = True
            if self._last > -math.inf:
                self.stream.write("\r" + self.line() + "\n")
                self.stream.flush()


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"
