"""Controllers of the gripper (``hydrogrip.controllers``): the paper's 2-DOF angle loop over a pressure
loop in discrete time, the closed loop on the plant, exact linearisation, robust tuning, gain sweeps.

Modules: :mod:`.control_law` (gains, limits, the CasADi update), :mod:`.loop` (closed-loop engines),
:mod:`.linearize` (Jacobians, discrete loops), :mod:`.tuning` (margins, robust PI search),
:mod:`.metrics` (response metrics), :mod:`.sweep` (serial / processes / Dask). Imports point to
:mod:`hydrogrip.dynamics` only.
"""

from .control_law import (AngleGains, Controller, ControllerParams, ControllerState, GainSchedule,  # noqa: F401
                          PressureGains, check_rate)
from .linearize import bandwidth_hz, linearize, loops  # noqa: F401
from .loop import ClosedLoopResult, LoopOptions, run_batch, run_closed_loop  # noqa: F401
from .tuning import RobustSet, Specs, TuneResult, tune, tune_siso  # noqa: F401

__all__ = ["AngleGains", "Controller", "ControllerParams", "ControllerState", "GainSchedule", "PressureGains",
           "check_rate", "bandwidth_hz", "linearize", "loops", "ClosedLoopResult", "LoopOptions", "run_batch",
           "run_closed_loop", "RobustSet", "Specs", "TuneResult", "tune", "tune_siso"]
