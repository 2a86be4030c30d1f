"""Progress of long runs on stderr: a redrawn bar on a terminal, plain lines now and then in a log.

On a terminal (``isatty()`` of the stream is true) the bar is tqdm's when
tqdm is installed, else one line rewritten with a carriage return. Anywhere
else (a batch job, ``2> log``, CI) nothing is redrawn: :class:`Progress`
writes one plain line at the start, one whenever another
:data:`BATCH_PERCENT` % of the total is done or :data:`BATCH_SECONDS` have
passed since the last line (checked when work is counted; never two within
:data:`BATCH_MIN_SECONDS`, so a bar that fills in a moment leaves just its
first and last line), and one at the end, each ending in a newline and
without escape sequences::

    12/64 packings (19%), 3.1 min elapsed, about 13 min left

What is left is estimated from the rate so far: items left / (items done
in this run / time elapsed).
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress", "BATCH_PERCENT", "BATCH_SECONDS", "BATCH_MIN_SECONDS", "format_seconds"]

#: On a non-terminal, a line each time another this many percent of the total is done.
BATCH_PERCENT = 10
#: On a non-terminal, a line when this many seconds passed since the last one (at the next count).
BATCH_SECONDS = 30.0
#: On a non-terminal, no line within this many seconds of the last one (but the last line, at the end).
BATCH_MIN_SECONDS = 2.0


def format_seconds(seconds: float) -> str:
    """A duration for people: ``"42 s"``, ``"3.1 min"``, ``"1.6 h"``.

    Examples
    --------
    >>> format_seconds(42.4), format_seconds(186), format_seconds(5760)
    ('42 s', '3.1 min', '1.6 h')
    """
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        minutes = seconds / 60
        return f"{minutes:.1f} min" if minutes < 20 else f"{minutes:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed stream
        return False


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

    Notes
    -----
    The stream is ``sys.stderr`` as it is when the object is made; whether
    it is a terminal is decided then (see the module text for what a
    non-terminal gets).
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
        self.stream = sys.stderr
        self.batch = False
        self._closed = False
        if not enabled:
            return
        if not _is_terminal(self.stream):
            self.batch = True
            self._last_t = self.t0
            self._last_step = self._step()
            extra = f", {initial} already done" if initial else ""
            self._write(f"{self._count()}{extra}")
            return
        try:
            from tqdm import tqdm
        except ImportError:
            self._line()
            return
        self.bar = tqdm(total=total, initial=initial, unit=unit, desc=desc or None, file=self.stream,
                        dynamic_ncols=True)

    # --- a non-terminal: plain lines -------------------------------------------------------------------------
    def _step(self) -> int:
        """How many :data:`BATCH_PERCENT` steps of the total are done."""
        return int(100 * self.done // (BATCH_PERCENT * self.total)) if self.total > 0 else 0

    def _count(self) -> str:
        label = f"{self.desc}: " if self.desc else ""
        pct = f" ({100 * self.done // self.total}%)" if self.total > 0 else ""
        return f"{label}{self.done}/{self.total} {self.unit}s{pct}"

    def _write(self, text: str):
        self.stream.write(text + "\n")
        self.stream.flush()

    def _batch_update(self):
        now = time.monotonic()
        step = self._step()
        since = now - self._last_t
        quiet = since < BATCH_MIN_SECONDS or (step <= self._last_step and since < BATCH_SECONDS)
        if quiet or self.done >= self.total:
            return  # the end gets its line from close()
        self._last_t, self._last_step = now, step
        elapsed = now - self.t0
        made = self.done - self.initial
        text = f"{self._count()}, {format_seconds(elapsed)} elapsed"
        if made > 0 and elapsed > 0:
            text += f", about {format_seconds((self.total - self.done) * elapsed / made)} left"
        self._write(text)

    def _batch_close(self):
        elapsed = time.monotonic() - self.t0
        made = self.done - self.initial
        rate = f", {made / elapsed:.3g} {self.unit}s/s" if made > 0 and elapsed > 0 else ""
        self._write(f"{self._count()} in {format_seconds(elapsed)}{rate}")

    # --- a terminal without tqdm: one rewritten line ---------------------------------------------------------
    def _line(self, end=""):
        elapsed = time.monotonic() - self.t0
        rate = (self.done - self.initial) / elapsed if elapsed > 0 else 0.0
        label = f"{self.desc}: " if self.desc else ""
        self.stream.write(f"\r{label}{self.done}/{self.total} {self.unit}s, {rate:.3g} {self.unit}s/s{end}")
        self.stream.flush()

    def update(self, k: int = 1):
        self.done += k
        if not self.enabled:
            return
        if self.batch:
            self._batch_update()
        elif self.bar is not None:
            self.bar.update(k)
        else:
            self._line()

    def note(self, text: str):
        """One line of news on stderr above the bar (shown only when the bar is)."""
        if not self.enabled:
            return
        if self.batch:
            self._write(text)
        elif self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            self.stream.write(f"\n{text}\n")
            self._line()

    def close(self):
        if not self.enabled:
            return
        if self.batch:
            if not self._closed:
                self._closed = True
                self._batch_close()
        elif self.bar is not None:
            self.bar.close()
        else:
            self._line("\n")
