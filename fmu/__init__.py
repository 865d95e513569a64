"""FMU export of the gripper plant and its controller, and the checks of the result.

Pipeline (one symbolic model, three consumers — this is the third): the assembled CasADi model
(:class:`hydrogrip.dynamics.plant.PlantModel`) or the controller's update law
(:class:`hydrogrip.controllers.control_law.Controller`) → :mod:`.spec` (variables, units, bounds,
start values, value references, ModelStructure from the CasADi sparsity) → :mod:`.export` (CasADi C
code generation of ``ode``/``out``/Jacobian/directional derivatives, ``model.c`` record, gcc) around
the generic FMI layer in ``fmu/c`` (one FMI 2 and one FMI 3 wrapper over one core, one Rosenbrock
co-simulation solver) → :mod:`.model_description` (modelDescription.xml, buildDescription.xml).

Checks: :mod:`.check` (fmpy validation, ME/CS runs against the native simulation, controller replay),
:mod:`.cosim` (Gauss–Seidel master over fmpy for plant + controller), :mod:`.libcosim_run` (the same
pair in libcosim, in its own process).

Command line: ``hydrogrip export-fmu`` and ``hydrogrip check-fmu`` (:mod:`hydrogrip.cmd_fmu`).
"""

from .export import export_fmu  # noqa: F401
from .spec import PLANT_OUTPUTS, FmuSpec, plant_spec  # noqa: F401

__all__ = ["export_fmu", "PLANT_OUTPUTS", "FmuSpec", "plant_spec"]
