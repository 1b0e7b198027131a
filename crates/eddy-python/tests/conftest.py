"""Shared fixtures: small scenes that step in milliseconds, and the `eddy` binary for the
comparisons with the CLI."""

import os
import pathlib
import shutil

import pytest

import eddy

ROOT = pathlib.Path(__file__).resolve().parents[3]


def small_dam(count=400, **overrides):
    """The default dam break with `count` particles."""
    return eddy.Simulation.preset("dam-break-2d", {"particles.count": count, **overrides})


@pytest.fixture
def dam():
    return small_dam()


@pytest.fixture(scope="session")
def eddy_bin():
    """The CLI: $EDDY_BIN (CI sets it, so these tests cannot be skipped there), else the
    release build of this checkout, else `eddy` on the PATH."""
    given = os.environ.get("EDDY_BIN")
    if given:
        if not os.access(given, os.X_OK):
            pytest.fail(f"EDDY_BIN={given} is not an executable")
        return given
    for candidate in (ROOT / "target" / "release" / "eddy", shutil.which("eddy")):
        if candidate and os.access(candidate, os.X_OK):
            return str(candidate)
    pytest.skip("no eddy binary: cargo build --release -p eddy-cli, or set EDDY_BIN")
