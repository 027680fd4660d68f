"""A minimal progress bar on stderr (shown only when stderr is a terminal, unless forced)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "synthesis") as bar: bar.update(n)``; silent when disabled."""

    def __init__(self, total: float, label: str, enabled: bool | None = None, unit: str = "s"):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.done = 0.0
        self._t0 = time.perf_counter()
        self._last = 0.0

    def __enter__(self):
        return self

    def update(self, amount: float) -> None:
        self.done += amount
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and self.done < self.total:
            return
        self._last = now
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        bar = "#" * int(frac * 30) + "-" * (30 - int(frac * 30))
        line = f"\r{self.label} [{bar}] {frac * 100:5.1f}% {self.done:.2f}/{self.total:.2f} {self.unit}"
        sys.stderr.write(f"{line} {now - self._t0:.1f} s")
        sys.stderr.flush()

    def __exit__(self, *exc):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
        return False
