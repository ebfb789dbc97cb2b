"""An unexpected exception reaches the user as one line and exit status 1, never a
traceback, unless they ask for it with ``--debug``."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from scissorfab.cli import EXIT_INTERNAL_ERROR, main

# The module, not the function that scissorfab.core re-exports under the same name.
core_simulate = importlib.import_module("scissorfab.core.kinematics.simulate")

RING = Path(__file__).resolve().parents[1] / "designs" / "hoberman-ring.structure.json"


@pytest.fixture
def broken_simulator(monkeypatch):
    def fail(*args, **kwargs):
        raise AttributeError("module 'manifold3d' has no attribute 'FillRule'")

    monkeypatch.setattr(core_simulate, "simulate", fail)


def test_an_internal_error_is_one_line_with_exit_status_1(broken_simulator, capsys):
    status = main(["simulate", str(RING)])
    err = capsys.readouterr().err
    assert status == EXIT_INTERNAL_ERROR == 1
    assert err.count("\n") == 1
    assert err == ("scissorfab simulate: internal error: AttributeError: module 'manifold3d' "
                   "has no attribute 'FillRule' (run again with --debug for the traceback, "
                   "and please report it)\n")


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback_wherever_it_stands(broken_simulator, capsys, where):
    argv = ["--debug", "simulate", str(RING)] if where == "before" else [
        "simulate", str(RING), "--debug"]
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 1
    assert "Traceback (most recent call last)" in err
    assert 'raise AttributeError("module' in err
    assert err.rstrip().endswith("and please report it)")


def test_a_user_error_still_exits_2_without_internal_error(capsys, tmp_path):
    status = main(["simulate", str(tmp_path / "missing.json")])
    err = capsys.readouterr().err
    assert status == 2
    assert "internal error" not in err and "Traceback" not in err
