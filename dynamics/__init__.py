"""hydrogrip.dynamics — the plant: parameter sets, the paper's static model, components, assembly, simulation.

This layer imports no other hydrogrip layer. Main entry points:

* :class:`~hydrogrip.dynamics.static_model.StaticModel` — the paper's static model (section 2);
* :class:`~hydrogrip.dynamics.plant.PlantModel` with :class:`~hydrogrip.dynamics.plant.Fidelity` and
  :class:`~hydrogrip.dynamics.plant.PlantParams` — the assembled CasADi plant: components
  (:mod:`~hydrogrip.dynamics.components`) connected by name from a connection list
  (:data:`~hydrogrip.dynamics.plant.GRIPPER`, :mod:`~hydrogrip.dynamics.assembly`), everything derived from
  it owned by ``model.derived`` (:mod:`~hydrogrip.dynamics.derived`), compiled code in
  :mod:`~hydrogrip.dynamics.compiled` (docs/architecture.md);
* :func:`~hydrogrip.dynamics.simulate.simulate`, :class:`~hydrogrip.dynamics.simulate.SimOptions`,
  :class:`~hydrogrip.dynamics.simulate.Stepper` — native integration.
"""

from .errors import HydrogripError, InputError, SolverError  # noqa: F401
from .parameters import ParameterError  # noqa: F401

__all__ = ["HydrogripError", "InputError", "SolverError", "ParameterError"]
