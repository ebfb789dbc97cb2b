"""scissorfab: design planar deployable objects from scissor linkages, and make them."""

__version__ = "0.1.0"
