"""Which layer every arm lies on, and where the layers are in z.

Two layers (paper §7, Fig. 11): every A1 arm on the top layer, every A2 arm on the bottom
one, so each joint joins a top arm to a bottom arm (docs/paper-notes.md §1).

Four layers (wood): units take turns along the chain. Even units (0, 2, ... from the
anchor) lie on the lower pair, A2 at layer 0 and A1 at layer 1; odd units on the upper
pair, A2 at layer 2 and A1 at layer 3. Same-layer arms are then two units apart instead
of neighbours: the neighbours that meet across a sharp vertex of the target (a star's tip)
or stand side by side in a compact line no longer share a plane. (A closed ring of an odd
number of units has one pair of neighbours on the same pair, its last and first units;
the clearance check judges them like any other pair.) Each unit's revolute
joint joins its own pair; a joint between units joins layers 1 and 2 (A1 of an even unit
to A2 of the next) or 0 and 3 (through the other two, on a spacer). Hardware stands out
of the stack only on its outer faces: a joint that ends inside the stack is set flush
(:mod:`scissorfab.fab.pins`).
"""

from __future__ import annotations

import numpy as np

from ..core.model.structure import Structure
from ..errors import Code, FabricationError, Problem
from .params import FabricationParams

__all__ = ["arm_layers", "layer_bottoms"]


def arm_layers(structure: Structure, layers: int) -> np.ndarray:
    """Layer of every arm, 0 the bottom; shape (A,) int.

    Parameters
    ----------
    structure : Structure
    layers : {2, 4}
    """
    topo = structure.topology
    upper = (topo.arm_side == 1).astype(int)           # A1 over A2 within a pair
    if layers == 2:
        return upper
    if layers != 4:
        raise FabricationError(Problem("layers", f"must be 2 or 4, got {layers!r}", Code.VALUE))
    position = np.empty(structure.n_arms, dtype=int)
    position[topo.units] = np.arange(len(topo.units))[:, None]
    return 2 * (position % 2) + upper


def layer_bottoms(params: FabricationParams) -> np.ndarray:
    """z of every layer's lower face (mm); shape (layers,). Layer l spans
    ``[z_l, z_l + thickness]``, with ``layer_gap`` between neighbours."""
    return np.arange(params.layers) * (params.thickness + params.layer_gap)
