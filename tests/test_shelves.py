"""The one shelf packer of build plates (next-fit) and stock sheets (first-fit)."""

from __future__ import annotations

import numpy as np
import pytest

from scissorfab.fab.printed.layout import EDGE, lay_out
from scissorfab.fab.wood.nesting import nest_rectangles
from scissorfab.fab.shelves import pack_shelves


def _pack(lengths, heights, policy, limit=(100.0, 100.0), gap=2.0):
    return pack_shelves(lengths, heights, limit=limit, start=(0.0, 0.0), gap=gap,
                        policy=policy)


def test_first_fit_fills_an_earlier_shelf_that_next_fit_has_left():
    # tallest first: 60 and 50 long open two shelves; 30 fits only beside the 60 one
    lengths, heights = [60.0, 50.0, 30.0], [40.0, 30.0, 20.0]
    first = _pack(lengths, heights, "first-fit", limit=(100.0, 200.0))
    nxt = _pack(lengths, heights, "next-fit", limit=(100.0, 200.0))
    assert first.along.tolist() == [0.0, 0.0, 62.0]
    assert first.across.tolist() == [0.0, 42.0, 0.0]
    assert nxt.along.tolist() == [0.0, 0.0, 52.0]
    assert nxt.across.tolist() == [0.0, 42.0, 42.0]


def test_rectangles_go_tallest_first_then_longest_and_keep_the_gap():
    packed = _pack([10.0, 30.0, 20.0], [5.0, 5.0, 9.0], "next-fit")
    # 20 x 9 first, then the 5 high ones longest first
    assert packed.along.tolist() == [54.0, 22.0, 0.0]
    assert packed.across.tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("policy", ["next-fit", "first-fit"])
def test_a_shelf_that_does_not_fit_opens_the_next_bin_at_the_start(policy):
    packed = pack_shelves([90.0] * 3, [45.0] * 3, limit=(95.0, 100.0), start=(5.0, 5.0),
                          gap=3.0, policy=policy)
    assert packed.bin.tolist() == [0, 0, 1]
    assert packed.across.tolist() == [5.0, 53.0, 5.0]
    assert packed.along.tolist() == [5.0, 5.0, 5.0]
    assert packed.n_bins == 2


@pytest.mark.parametrize("policy", ["next-fit", "first-fit"])
def test_a_rectangle_exactly_as_long_as_the_room_fits(policy):
    packed = _pack([100.0, 100.0 + 1e-12], [10.0, 10.0], policy)
    assert packed.bin.tolist() == [0, 0]
    assert packed.n_bins == 1


def test_no_rectangles_no_bins():
    packed = _pack([], [], "first-fit")
    assert packed.n_bins == 0 and packed.bin.shape == (0,)


def test_an_unknown_policy_is_refused():
    with pytest.raises(KeyError):
        _pack([1.0], [1.0], "best-fit")


def test_plates_and_sheets_place_the_same_rectangles_as_their_policies_say():
    # squares of 40 on a 100 x 100 room: two per shelf, two shelves per bin
    rng = np.random.default_rng(3)
    sizes = np.full((5, 2), 40.0)
    squares = [np.array([[0, 0], [40, 0], [40, 40], [0, 40]], float) + rng.normal(size=2)
               for _ in range(5)]
    plates = lay_out(squares, [f"p{k}" for k in range(5)], plate=(100 + 2 * EDGE,) * 2,
                     spacing=5.0)
    sheets = nest_rectangles(sizes, sheet=(110.0, 110.0), spacing=5.0, grain=True)
    assert plates.plate.tolist() == sheets.sheet.tolist() == [0, 0, 0, 0, 1]
    assert np.allclose(plates.boxes[:, :2] - EDGE, sheets.origin - 5.0)
