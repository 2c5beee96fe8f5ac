"""The first run after an install compiles part of the family kernels in a second process.

The families' kernels are compiled independently of each other and of the step loop
(:mod:`legsim.forces.compiled_call`), so on a machine with two cores or more the first run
hands the kernels that numba's on-disk cache lacks, beyond the first half, to a second Python
process (:func:`compile_elsewhere`), compiles the rest itself meanwhile, waits, and loads the
second process's kernels from the cache. The second process only fills the cache: what it
compiles is what this process would have compiled (the same sources, signatures and options),
and numba writes every cache file by an atomic rename. Nothing of this runs when the kernels
are cached, when the cache cannot be written or checked, or on one core: this process then
compiles everything, as numba does by itself. A second process that fails costs its time only:
this process compiles what it left.
"""

from __future__ import annotations

import importlib
import os
import pickle
import subprocess
import sys
from pathlib import Path

from numba.core.caching import NullCache

#: the folder holding the ``legsim`` package (the second process imports the same one)
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])


def cached(kernel, signature: tuple) -> bool | None:
    """Whether numba's on-disk cache holds ``kernel`` compiled for ``signature``, current
    (None when that cannot be told, or the cache is off or cannot be written)."""
    cache = getattr(kernel, "_cache", None)
    if cache is None or isinstance(cache, NullCache):
        return None
    try:
        path = cache.cache_path
        if not (os.path.isdir(path) and os.access(path, os.W_OK)):
            return None
        key = cache._index_key(signature, kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except (AttributeError, TypeError, ValueError, OSError, EOFError, pickle.UnpicklingError):
        # numba's cache internals changed, or an index is unreadable: compile here
        return None


def compile_elsewhere(jobs) -> subprocess.Popen | None:
    """Start a second process compiling ``jobs`` ((kernel, signature) pairs) into numba's
    on-disk cache; None when there is nothing worth it (fewer than two cores)."""
    if not jobs or (os.cpu_count() or 1) < 2:
        return None
    work = [(k.py_func.__module__, k.__name__, signature) for k, signature in jobs]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (_PACKAGE_ROOT, env.get("PYTHONPATH")) if p)
    try:
        child = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        child.stdin.write(pickle.dumps(work))
        child.stdin.close()
    except (OSError, pickle.PicklingError):
        return None
    return child


def wait_for(child: subprocess.Popen, timeout_s: float = 600.0) -> None:
    """Wait for the second process; one that hangs is ended after ``timeout_s`` (what it has
    not cached is then compiled here)."""
    try:
        child.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def main() -> None:
    """The second process: compile each (module, kernel name, signature) read from stdin."""
    for module, name, signature in pickle.loads(sys.stdin.buffer.read()):
        getattr(importlib.import_module(module), name).compile(signature)


if __name__ == "__main__":
    main()
