"""hydrogrip.dynamics — the plant: parameter sets, the paper's static model, components, assembly, simulation.

This layer imports no other hydrogrip layer. Main entry points:

* :class:`~hydrogrip.dynamics.static_model.StaticModel` — the paper's static model (section 2);
* :class:`~hydrogrip.dynamics.plant.PlantModel` with :class:`~hydrogrip.dynamics.plant.Fidelity` and
  :class:`~hydrogrip.dynamics.plant.PlantParams` — the assembled CasADi plant;
* :func:`~hydrogrip.dynamics.simulate.simulate`, :class:`~hydrogrip.dynamics.simulate.SimOptions`,
  :class:`~hydrogrip.dynamics.simulate.Stepper` — native integration.
"""

from .errors import HydrogripError, InputError, SolverError  # noqa: F401
from .parameters import ParameterError  # noqa: F401
