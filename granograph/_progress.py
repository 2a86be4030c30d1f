"""Progress of long runs on stderr: tqdm when it is installed, else one rewritten line."""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """done/total and the rate of ``unit`` per second on stderr.

    Parameters
    ----------
    total : int
    initial : int
        Items already done (a resumed run).
    enabled : bool
        False shows nothing.
    unit : str
        What is counted (``"packing"``, ``"file"`` ...).
    desc : str, optional
        A label in front of the bar.
    """

    def __init__(self, total: int, initial: int = 0, enabled: bool = True, *, unit: str = "item", desc: str = ""):
        self.enabled = enabled
        self.total = total
        self.done = initial
        self.initial = initial
        self.unit = unit
        self.desc = desc
        self.t0 = time.monotonic()
        self.bar = None
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            self._line()
            return
        self.bar = tqdm(total=total, initial=initial, unit=unit, desc=desc or None, file=sys.stderr,
                        dynamic_ncols=True)

    def _line(self, end=""):
        elapsed = time.monotonic() - self.t0
        rate = (self.done - self.initial) / elapsed if elapsed > 0 else 0.0
        label = f"{self.desc}: " if self.desc else ""
        sys.stderr.write(f"\r{label}{self.done}/{self.total} {self.unit}s, {rate:.3g} {self.unit}s/s{end}")
        sys.stderr.flush()

    def update(self, k: int = 1):
        self.done += k
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(k)
        else:
            self._line()

    def note(self, text: str):
        """One line of news on stderr above the bar (shown only when the bar is)."""
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            sys.stderr.write(f"\n{text}\n")
            self._line()

    def close(self):
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.close()
        else:
            self._line("\n")
