"""The shortest beam is one rule: the optimiser's floor is what the fabrication check asks."""

from __future__ import annotations

import numpy as np
import pytest

from scissorfab.core.model.examples import hoberman_ring
from scissorfab.core.model.parts import WALL, least_beam
from scissorfab.core.optimisation.optimize import default_min_beam
from scissorfab.fab.params import FabricationParams


@pytest.mark.parametrize("pin, clearance", [(3.0, 0.25), (2.0, 0.1), (2.7, 0.3)])
def test_the_optimisers_floor_is_the_fabrication_checks_shortest_beam(pin, clearance):
    params = FabricationParams(pin_diameter=pin, hole_clearance=clearance)
    ring = hoberman_ring().with_records(fabrication=params.to_dict())
    floor = default_min_beam(ring)
    assert floor == pytest.approx(params.hole_diameter + WALL)
    assert floor == least_beam(params.hole_diameter)
    ids = ["A", "B"]
    # a beam at the optimiser's floor passes the check, one a hundredth of a mm shorter
    # is refused, with the rule's code
    assert params.beam_problems(np.array([[floor, 10.0], [10.0, floor]]), ids) == []
    short = params.beam_problems(np.array([[floor - 0.01, 10.0], [10.0, 10.0]]), ids)
    assert len(short) == 1 and short[0].code.value == "beam" and "arm A" in short[0]


def test_without_a_fabrication_record_the_floor_is_the_default_parts():
    ring = hoberman_ring()
    assert not ring.fabrication
    assert default_min_beam(ring) == least_beam(FabricationParams().hole_diameter)
