"""Straight arms from two starts (core/straighten.py, paper §7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scissorfab.core.examples import hoberman_ring
from scissorfab.core.optimize import optimize
from scissorfab.core.simulate import simulate
from scissorfab.core.straighten import optimize_straight, straighten_at_chords
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import construct_design, design_structure

DESIGNS = Path(__file__).resolve().parent.parent / "designs"


def _straightness(pins: np.ndarray) -> np.ndarray:
    """Distance (mm) of each arm's pivot from the line through its end pins."""
    d = pins[:, 2] - pins[:, 0]
    e = pins[:, 1] - pins[:, 0]
    return np.abs(d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]) / np.linalg.norm(d, axis=1)


def test_chord_straightening_keeps_every_end_pin_and_makes_the_arms_straight():
    ring = hoberman_ring()
    assert _straightness(ring.pins).min() > 1.0        # bent arms to begin with
    flat, moved = straighten_at_chords(ring)
    assert moved.all()
    assert np.array_equal(flat.pins[:, [0, 2]], ring.pins[:, [0, 2]])
    assert _straightness(flat.pins).max() < 1e-9
    a1, a2 = ring.topology.units.T
    assert np.array_equal(flat.pins[a1, 1], flat.pins[a2, 1])   # one pivot per unit
    # The pivot lies between the end pins, not beyond them.
    t = (np.einsum("ij,ij->i", flat.pins[:, 1] - flat.pins[:, 0],
                   flat.pins[:, 2] - flat.pins[:, 0])
         / np.einsum("ij,ij->i", flat.pins[:, 2] - flat.pins[:, 0],
                     flat.pins[:, 2] - flat.pins[:, 0]))
    assert (t > 0).all() and (t < 1).all()


def test_chord_straightening_keeps_the_t0_state_of_a_constructed_design():
    con = construct_design(read_design(DESIGNS / "line-star-shelf.toml"))
    flat, moved = straighten_at_chords(con.structure)
    assert moved.all()
    dep = simulate(flat, times=[0.0])
    world = dep.arm_pins(flat.pins, 0)
    env = con.structure.topology.envelope
    assert np.abs(world.reshape(-1, 2)[env]
                  - con.structure.pins.reshape(-1, 2)[env]).max() < 1e-9


def test_units_whose_chords_do_not_cross_inside_both_arms_are_left_alone():
    ring = hoberman_ring()
    pins = ring.pins.copy()
    a1, a2 = ring.topology.units[0]
    # Unit 0's A2 folded onto A1's chord line: parallel chords, no crossing to pivot at.
    pins[a2] = pins[a1] + [0.0, 5.0]
    flat, moved = straighten_at_chords(ring.with_pins(pins))
    assert not moved[0] and moved[1:].all()
    assert np.array_equal(flat.pins[[a1, a2]], pins[[a1, a2]])


def test_the_better_of_the_two_straight_starts_is_kept():
    con = construct_design(read_design(DESIGNS / "line-chair.toml"))
    s = con.structure
    got = optimize_straight(s, samples=20)
    own = optimize(s, straight_arms=True, samples=20)
    chords = optimize(straighten_at_chords(s)[0], straight_arms=True, samples=20)
    assert got.valid and _straightness(got.structure.pins).max() < 1e-9
    assert own.valid and chords.valid
    assert got.after.E_overall == min(own.after.E_overall, chords.after.E_overall)
    with pytest.raises(TypeError, match="straight_arms"):
        optimize_straight(s, straight_arms=False)


def test_the_star_shelf_straightens_from_its_chords():
    # From the optimiser's own straightening its two end units start crossed, and the
    # design was refused ("the optimiser could not produce a valid structure").
    outcome = design_structure(DESIGNS / "line-star-shelf.toml")
    assert outcome.optimization.valid
    assert _straightness(outcome.structure.pins).max() < 1e-9
    assert outcome.structure.metrics["D_max"] < 1e-6
