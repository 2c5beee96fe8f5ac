"""A kernel whose callee in another module changed is compiled afresh, never loaded stale.

numba stamps a cached function with its own file: edit only the callee's module and numba by
itself loads the caller's old machine code (the first test shows it, so that the second can
fail). With :class:`legsim.forces.compile_cache.SourcesLocator` the stamp covers every source of
the folder, and the edit is seen. Each run is a fresh process, as a user's next command is.
"""

import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from legsim.forces import compile_cache

CALLER = """
import numba
from callee import value

@numba.njit(cache=True)
def kernel():
    return value()
"""
CALLEE = """
import numba

@numba.njit(cache=True)
def value():
    return {}
"""
RUN = """
import sys
from pathlib import Path
sys.path.insert(0, {folder!r})
if {with_locator}:
    from legsim.forces.compile_cache import SourcesLocator, install

    class Here(SourcesLocator):
        folders = (Path({folder!r}).resolve(),)

    install(Here)
from caller import kernel
print(kernel())
"""


def _kernel_value(folder: Path, with_locator: bool) -> int:
    env = {**os.environ, "PYTHONPATH": str(Path(compile_cache.__file__).parents[2])}
    env.pop("NUMBA_CACHE_DIR", None)  # the cache next to the sources, as for an install
    script = RUN.format(folder=str(folder), with_locator=with_locator)
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], env=env,
                          capture_output=True, text=True, timeout=300, check=True)
    return int(done.stdout.split()[-1])


def _edit_callee(folder: Path, value: int) -> None:
    path = folder / "callee.py"
    before = path.stat().st_mtime_ns
    path.write_text(CALLEE.format(value))
    os.utime(path, ns=(before + 2_000_000_000, before + 2_000_000_000))  # a later mtime


def _kernels(folder: Path) -> Path:
    folder.mkdir()
    (folder / "caller.py").write_text(CALLER)
    (folder / "callee.py").write_text(CALLEE.format(1))
    return folder


def test_numba_alone_loads_the_callers_stale_code(tmp_path):
    folder = _kernels(tmp_path / "plain")
    assert _kernel_value(folder, with_locator=False) == 1
    _edit_callee(folder, 2)
    assert _kernel_value(folder, with_locator=False) == 1  # the stale entry: what we guard


@pytest.mark.slow  # three fresh processes, each compiling: 15 s on the loaded 2-core machine
def test_an_edit_of_the_callee_recompiles_the_caller(tmp_path):
    folder = _kernels(tmp_path / "stamped")
    assert _kernel_value(folder, with_locator=True) == 1
    _edit_callee(folder, 2)
    assert _kernel_value(folder, with_locator=True) == 2
    assert _kernel_value(folder, with_locator=True) == 2  # and it is cached again


def test_importing_legsim_changes_no_file(tmp_path):
    """``import legsim`` writes and deletes nothing (the cache is numba's, at compile time)."""
    package = Path(compile_cache.__file__).parents[1]
    before = {p: p.stat().st_mtime_ns for p in package.rglob("*") if p.is_file()}
    env = {**os.environ, "PYTHONPATH": str(package.parent)}
    subprocess.run([sys.executable, "-c", "import legsim"], env=env, check=True, timeout=300)
    after = {p: p.stat().st_mtime_ns for p in package.rglob("*") if p.is_file()}
    changed = {p for p in before.keys() | after.keys() if before.get(p) != after.get(p)}
    assert not {p for p in changed if "__pycache__" not in p.parts or p.suffix != ".pyc"}


def test_the_stamp_covers_every_source_of_the_compiled_folders(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "one.py").write_text("x = 1\n")
    (b / "two.py").write_text("y = 2\n")
    first = compile_cache.sources_digest((a, b))
    (b / "two.py").write_text("y = 3\n")
    compile_cache.sources_digest.cache_clear()
    assert compile_cache.sources_digest((a, b)) != first
    assert [f.name for f in compile_cache.COMPILED_FOLDERS] == ["forces", "engine"]


def _index(folder: Path, stamp: bytes) -> None:
    """An index of the step loop as numba writes it: its version, then (stamp, overloads)."""
    import numba

    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "loop.run_steps-79.py311.nbi", "wb") as f:
        pickle.dump(numba.__version__, f)
        f.write(pickle.dumps((stamp, {})))


def test_the_compile_notice_looks_where_numba_caches(tmp_path, monkeypatch):
    """With NUMBA_CACHE_DIR set, the kernels count as compiled when that folder holds the step
    loop's index with today's stamp, and not when its stamp is of other sources."""
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    loop_file = Path(compile_cache.__file__).parents[1] / "engine" / "loop.py"
    folder = compile_cache.cache_folder(loop_file)
    assert folder is not None and tmp_path in folder.parents
    assert not compile_cache.kernels_compiled()
    _index(folder, b"other sources")
    assert not compile_cache.kernels_compiled()
    _index(folder, compile_cache.sources_digest(compile_cache.COMPILED_FOLDERS))
    assert compile_cache.kernels_compiled()
