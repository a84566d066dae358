"""Time integration: the only RK4/Euler step (:mod:`.integrate`), compiled evaluation of
CasADi Functions (:mod:`.compile`), :class:`~.simulation.Simulation`, a model on a time grid,
and :class:`~.plant.SteppedPlant`, the same stepped by a script (:meth:`Simulation.plant`)."""

from .plant import SteppedPlant
from .simulation import Simulation, Trajectory

__all__ = ["Simulation", "SteppedPlant", "Trajectory"]
