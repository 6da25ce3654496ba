"""Progress of a run on a terminal: cells covered and simulated time, drawn on stderr."""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable


class RunProgress:
    """A trace sink that passes every event on and, on a terminal, shows cells covered and
    simulated time on stderr once the run has taken :data:`DELAY_S` of wall time.

    Wall-clock time decides only whether and how often the line is drawn; the events, and so
    the run, are the same with or without it."""

    DELAY_S = 2.0
    EVERY_S = 0.25  # redraw at most this often

    def __init__(self, sink: Callable[[dict], None], cells: int, enabled: bool) -> None:
        self.sink, self.cells, self.enabled = sink, cells, enabled
        self.covered = 0
        self._start = self._drawn = time.monotonic()
        self._bar = None

    def __call__(self, event: dict) -> None:
        self.sink(event)
        kind = event["type"]
        if kind == "covered":
            self.covered += 1
        elif kind == "double_covered":
            self.covered -= 1
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._drawn < self.EVERY_S or now - self._start < self.DELAY_S:
            return
        self._drawn = now
        text = f"t = {event['t']:.0f} s simulated, {now - self._start:.0f} s wall"
        if self._bar is None:
            from tqdm import tqdm

            size = shutil.get_terminal_size()  # 80 x 24 where the terminal says 0 x 0
            self._bar = tqdm(total=self.cells, initial=self.covered, desc=text, file=sys.stderr,
                             leave=False, ncols=size.columns, nrows=size.lines,
                             bar_format="covered {n}/{total} cells |{bar}| {desc}")
            return
        self._bar.n = self.covered
        self._bar.set_description_str(text, refresh=False)
        self._bar.refresh()

    def close(self) -> None:
        """Take the line off the terminal (the summary line follows)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
