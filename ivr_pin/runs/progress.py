"""Progress of a command on stderr: a tqdm bar on a terminal, a few plain lines off one.

A tqdm bar redraws itself many times a second with carriage returns; written to a file
(``ivr-pin track ... 2> log``) every redraw stays, thousands of them in a run. So off a terminal
:class:`Progress` writes a plain line instead, at most once every :data:`LINE_EVERY_S` seconds of
wall time and once when the work is done::

    track: 301/900 frames, 10.0 s
    track: 900/900 frames in 29.8 s

Every command of ``ivr-pin`` that shows progress goes through it::

    with Progress(frames, "track", "frame") as bar:
        run_tracking(..., progress=lambda done, total: bar.update_to(done))
"""

import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

LINE_EVERY_S = 10.0
"""Off a terminal: the least wall time between two progress lines, s."""


def is_terminal(stream: TextIO) -> bool:
    """Whether ``stream`` is a terminal (``isatty()``); ``False`` for a stream without one or
    a closed one."""
    isatty = getattr(stream, "isatty", None)
    if isatty is None:
        return False
    try:
        return bool(isatty())
    except (ValueError, OSError):
        return False


class Progress:
    """How far a command is through ``total`` units of work, shown on ``stream``.

    On a terminal (:func:`is_terminal`), a tqdm bar; otherwise a line ``desc: done/total units``
    every :data:`LINE_EVERY_S` seconds at most and one when ``done`` reaches ``total`` (or, if it
    never does, when the progress is closed after some work was done).

    Args:
        total: units of work in all (≥ 1).
        desc: what is in progress (the command's name).
        unit: the unit of work, singular (``frame``, ``episode``).
        stream: where to write (default: ``sys.stderr`` when the progress is made).
        every_s: off a terminal, the least wall time between two lines, s.
        clock: the wall clock, s (for tests).
    """

    def __init__(
        self,
        total: int,
        desc: str,
        unit: str,
        stream: TextIO | None = None,
        every_s: float = LINE_EVERY_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = total
        self.desc = desc
        self.unit = unit
        self.done = 0
        self._stream = sys.stderr if stream is None else stream
        self._every_s = every_s
        self._clock = clock
        self._began = self._last_line = clock()
        self._printed = 0  # ``done`` when the last line was written
        self._note = ""
        self.on_terminal = is_terminal(self._stream)
        """Whether the progress shows as a tqdm bar (else as lines)."""
        self._bar: tqdm | None = None
        if self.on_terminal:
            self._bar = tqdm(total=total, desc=desc, unit=unit, file=self._stream)

    def update_to(self, done: int, note: str | None = None) -> None:
        """``done`` units of the ``total`` are done, with ``note`` on what is in progress
        (kept until another note is given)."""
        self.done = done
        if note is not None:
            self._note = note
        if self._bar is not None:
            if note is not None:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(done - self._bar.n)
            return
        now = self._clock()
        finished = done >= self.total > self._printed
        if finished or (done > self._printed and now - self._last_line >= self._every_s):
            self._line(now)

    def close(self) -> None:
        """End the bar; off a terminal, write the last line if work was done since the last."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.done > self._printed:
            self._line(self._clock())

    def _line(self, now: float) -> None:
        elapsed = now - self._began
        units = self.unit if self.total == 1 else f"{self.unit}s"
        when = f" in {elapsed:.1f} s" if self.done >= self.total else f", {elapsed:.1f} s"
        note = f" ({self._note})" if self._note else ""
        print(
            f"{self.desc}: {self.done}/{self.total} {units}{when}{note}",
            file=self._stream,
            flush=True,
        )
        self._last_line, self._printed = now, self.done

    def __enter__(self) -> "Progress":
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
