"""Geometry optimisation (paper §6-7): the objective (Eqs. 11-15), the optimiser and its
methods, the checks a result must pass, Table 2, straight arms and shared shapes."""

#: The methods of :func:`.optimize.optimize` (``optimizer=``), by name: here, so that the
#: design-file rules read them without importing the optimiser.
OPTIMIZERS = ("fast", "paper")
