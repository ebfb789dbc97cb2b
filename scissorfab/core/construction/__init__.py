"""Topology construction (paper §5): the vertex correspondence, structure segments, joint
and parallel units, their assembly into one chain, its anchor, and line chains."""
