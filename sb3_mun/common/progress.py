"""Progress of long work: a bar on a terminal (tqdm's rich bar, the library of SB3's
``progress_bar=True``), else plain lines (logs, CI, a pipe): one when a stage starts, one at
most every :data:`LINE_EVERY_S` seconds while it runs, one when it ends."""

from __future__ import annotations

import sys
import time
import warnings
from typing import Any, Optional, TextIO

#: seconds between the plain lines of a stage that is still running
LINE_EVERY_S = 30.0


class Progress:
    """Progress over ``total`` units of one stage.

    :param total: units of work (UDs, cells)
    :param desc: the stage, e.g. ``"round 3: labelling"``
    :param bar: a bar when the stream is a terminal (``False``: plain lines, as ``--no-progress-bar``)
    :param stream: where it goes (default ``sys.stderr``)
    :param enabled: ``False``: nothing at all (``verbose=0``)
    """

    def __init__(self, total: int, desc: str, bar: bool = True, stream: Optional[TextIO] = None,
                 enabled: bool = True) -> None:
        self.total, self.desc, self.enabled = int(total), desc, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.postfix = ""
        self._t0 = self._last_line = time.time()
        self._bar = None
        if not enabled:
            return
        if bar and getattr(self.stream, "isatty", lambda: False)():
            with warnings.catch_warnings():  # tqdm.rich is marked experimental
                warnings.simplefilter("ignore")
                from tqdm.rich import tqdm

                self._bar = tqdm(total=self.total, desc=desc)
        else:
            self._line(f"{desc}: 0/{self.total}")

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)
        self._last_line = time.time()

    def update(self, n: int = 1, **postfix: Any) -> None:
        """``n`` more units done; ``postfix``: what to show beside the count (budget left, a score)."""
        if not self.enabled:
            return
        self.done += n
        if postfix:
            self.postfix = ", ".join(f"{k} {v}" for k, v in postfix.items())
        if self._bar is not None:
            if postfix:
                self._bar.set_postfix_str(self.postfix, refresh=False)
            self._bar.update(n)
        elif time.time() - self._last_line >= LINE_EVERY_S:
            self._line(f"{self.desc}: {self.done}/{self.total} ({time.time() - self._t0:.0f} s"
                       + (f"; {self.postfix}" if self.postfix else "") + ")")

    def close(self, note: str = "") -> None:
        """End the stage: the bar closed, or its last line.

        :param note: said after the count (``"stopped: the time budget is spent"``)
        """
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
            if note:
                self._line(f"{self.desc}: {note}")
            return
        self._line(f"{self.desc}: {self.done}/{self.total} in {time.time() - self._t0:.0f} s"
                   + (f"; {self.postfix}" if self.postfix else "") + (f"; {note}" if note else ""))
