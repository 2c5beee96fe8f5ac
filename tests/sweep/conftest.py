"""Sweep fixtures: a short free-swing base scenario and a writer for sweep files."""

from __future__ import annotations

import re
import textwrap

import pytest

from legsim.scenario import builtin

#: 12 ms: 121 samples at 10 kHz, longer than the CFC 600 filter's 100-sample padding (no
#: end-effect warning), and about 0.05 s of wall time a run
SHORT_MS = 12.0


@pytest.fixture(scope="session")
def short_base(tmp_path_factory):
    """The built-in free-swing scenario cut to SHORT_MS, as a scenario file."""
    text, n = re.subn(r"(?m)^duration_ms\s*=.*$", f"duration_ms = {SHORT_MS}",
                      builtin.path("free-swing").read_text())
    assert n == 1
    path = tmp_path_factory.mktemp("base") / "short-swing.toml"
    path.write_text(text)
    return path


@pytest.fixture
def sweep_file(tmp_path, short_base):
    """Write a sweep file on the short base: ``sweep_file(body)`` -> its path."""

    def write(body: str, name: str = "sweep.toml", base=None):
        path = tmp_path / name
        path.write_text(f'base = "{base or short_base}"\n' + textwrap.dedent(body))
        return path

    return write
