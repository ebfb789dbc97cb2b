"""The data model (paper §3.1): curves and geometry, the one tolerance object, the scissor
unit types, the structure, how its envelope follows its shapes, reference structures and
the built-in shapes of design files."""
