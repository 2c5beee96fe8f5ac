"""Imported only by the local workers' fork server (multiprocessing's "forkserver" start method,
this module its preload; :mod:`legsim.sweep.runner`): importing it warms the importing process.

The fork server is one clean process per study process. It imports legsim, loads the built-in
model and the compiled kernels from numba's cache and runs the warm-up leg
(:func:`legsim.sweep.worker.warm`) once; every local worker is then a fork of it, warm from its
first instruction. A spawned worker did all of that itself, each worker and each pool again
(about 2-3 s on the benchmark machine); a fork takes milliseconds, so a second pool in one
process (a sweep after a sweep, a pool restarted after a worker died) starts at once.

On Linux the server asks the kernel to kill it when the process that started it dies
(``PR_SET_PDEATHSIG``), and each worker asks the same of the server, so no worker outlives its
study however the study ends.
"""

from __future__ import annotations

import signal
import sys

_PR_SET_PDEATHSIG = 1  # linux/prctl.h

if sys.platform.startswith("linux"):
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass

from legsim.sweep import worker  # noqa: E402 - after the death signal: a slow import may be cut

worker.warm()
#: read by a worker forked from this server: it need not warm again
WARMED = True
