"""Keep numba's on-disk cache of the compiled kernels honest.

numba stamps a cached function with its own source file only: a kernel that calls functions of
other modules (the generated force call calls every family, the step loop calls the force call)
would keep its old machine code when one of those changes, and silently compute the old
physics. So the kernels of ``forces/`` and ``engine/`` are cached under a stamp of all their
sources together (:class:`SourcesLocator`): after any edit of either package numba finds every
cached entry stale, compiles afresh and overwrites it. Nothing is deleted; a cache folder that
cannot be written leaves numba compiling in memory, as it does by itself.

:func:`install` puts the locator first in numba's list; ``legsim.forces`` does it on import,
before any of its kernels is declared (numba picks a function's locator at ``njit``).
"""

from __future__ import annotations

import functools
import hashlib
import pickle
from pathlib import Path

from numba.core import caching

#: numba's cache machinery (named ``_CacheImpl`` before numba 0.61)
_CACHE_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl
_HERE = Path(__file__).resolve().parent
#: the folders whose njit functions call each other across modules
COMPILED_FOLDERS = (_HERE, _HERE.parent / "engine")


@functools.cache
def sources_digest(folders: tuple[Path, ...]) -> bytes:
    """SHA-256 over the names and bytes of every ``*.py`` of ``folders`` (once per process)."""
    digest = hashlib.sha256()
    for folder in folders:
        for source in sorted(folder.glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.digest()


class _Stamped:
    """numba's own locator for a function, with the stamp of all the folders' sources."""

    def __init__(self, inner, stamp: bytes):
        self._inner, self._stamp = inner, stamp

    def ensure_cache_path(self):
        return self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    def get_source_stamp(self):
        return self._stamp


class SourcesLocator:
    """A numba cache locator for the functions defined in ``folders``: where numba would put
    their cache, stamped with :func:`sources_digest` of the folders (a subclass may set others)."""

    folders: tuple[Path, ...] = COMPILED_FOLDERS

    @classmethod
    def from_function(cls, py_func, py_file):
        if Path(py_file).resolve().parent not in cls.folders:
            return None
        for other in _CACHE_IMPL._locator_classes:
            if isinstance(other, type) and issubclass(other, SourcesLocator):
                continue
            inner = other.from_function(py_func, py_file)
            if inner is not None:
                return _Stamped(inner, sources_digest(cls.folders))
        return None


def install(locator: type = SourcesLocator) -> None:
    """Put ``locator`` first in numba's cache locators (once)."""
    classes = _CACHE_IMPL._locator_classes
    if locator not in classes:
        classes.insert(0, locator)


def cache_folder(source: Path) -> Path | None:
    """The folder where numba caches the njit functions of the file ``source``: the one of
    ``NUMBA_CACHE_DIR`` when it is set, else ``__pycache__`` beside the file, else numba's
    user-wide folder (None when numba could cache nothing from there)."""

    def probe():  # numba's locators read a function's first line only
        pass

    locator = SourcesLocator.from_function(probe, str(source))
    return None if locator is None else Path(locator.get_cache_path())


def kernels_compiled() -> bool:
    """Whether the step loop's compiled kernel is in the on-disk cache and current (False on
    the first run after an install or a source change: that run compiles every kernel first)."""
    stamp = sources_digest(COMPILED_FOLDERS)
    folder = cache_folder(_HERE.parent / "engine" / "loop.py")
    for index in (folder.glob("loop.run_steps-*.nbi") if folder is not None else ()):
        try:
            with open(index, "rb") as f:
                pickle.load(f)  # numba's version
                if pickle.loads(f.read())[0] == stamp:
                    return True
        except (OSError, EOFError, pickle.UnpicklingError, IndexError, TypeError):
            continue  # an unreadable index is no compiled kernel
    return False
