"""The progress of a sweep on stderr: tqdm when installed, else a plain counter."""

from __future__ import annotations

import sys
import time


class Progress:
    """tqdm when installed, else a counter on stderr (at most twice a second)."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.n, self.errors, self.last = total, enabled, 0, 0, 0.0
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", disable=not enabled)
        except ImportError:
            self.bar = None

    def update(self, row: dict) -> None:
        self.n += 1
        self.errors += row["status"] != "ok"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(errors=self.errors, refresh=False)
        elif self.enabled and (time.monotonic() - self.last > 0.5 or self.n == self.total):
            self.last = time.monotonic()
            print(f"\rsweep: {self.n}/{self.total} runs, {self.errors} errors", end="",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.n:
            print(file=sys.stderr)
