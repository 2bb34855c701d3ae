"""The sweep's progress bar on stderr (tqdm): points done, how many are not verified, rate and time left."""

from __future__ import annotations

import sys

from tqdm import tqdm


class Progress:
    """Points done and how many are not verified, as a tqdm bar (redrawn on a terminal, a line every few seconds
    in a log); disabled, it only counts."""

    def __init__(self, total: int, stream=None, enabled: bool = True):
        self.total, self.done, self.failed = total, 0, 0
        stream = stream or sys.stderr
        tty = hasattr(stream, "isatty") and stream.isatty()
        self._bar = tqdm(total=total, file=stream, disable=not (enabled and total > 0), unit="point",
                         mininterval=0.5 if tty else 10.0, ascii=not tty, dynamic_ncols=tty, leave=True)

    def update(self, status: str) -> None:
        self.done += 1
        self.failed += status != "verified"
        self._bar.set_postfix_str(f"{self.failed} not verified", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()
