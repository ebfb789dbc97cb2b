"""Shared fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def repo_root() -> Path:
    return ROOT


def pytest_configure(config):
    # Slicing the plates for the BOM's print estimate takes seconds to minutes a build
    # (scissorfab.fab.printed.slicer); builds in tests, and the commands they run, skip it. The
    # tests of the estimate name the program themselves.
    os.environ["SCISSORFAB_SLICER"] = ""
