"""The progress of a sweep on stderr: tqdm when installed, else a plain counter."""

from __future__ import annotations

import sys
import time


class Progress:
    """Runs done of ``total``, with the errors so far.

    tqdm draws the bar when it is installed. Otherwise a counter: redrawn in place at most
    twice a second on a terminal, or one line at most every 10 s when stderr is a log file.
    """

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.n, self.errors, self.last = total, enabled, 0, 0, 0.0
        self.tty = sys.stderr.isatty()
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", disable=not enabled)
        except ImportError:
            self.bar = None

    def update(self, row: dict) -> None:
        """Count one finished run (its row, for the status)."""
        self.n += 1
        self.errors += row["status"] != "ok"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(errors=self.errors, refresh=False)
            return
        pause = 0.5 if self.tty else 10.0
        if self.enabled and (time.monotonic() - self.last > pause or self.n == self.total):
            self.last = time.monotonic()
            text = f"sweep: {self.n}/{self.total} runs, {self.errors} errors"
            print(f"\r{text}" if self.tty else text, end="" if self.tty else "\n",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        """End the bar (a newline after the in-place counter)."""
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.n and self.tty:
            print(file=sys.stderr)
