"""The plant as a python-control :class:`control.NonlinearIOSystem`.

:func:`plant_iosys` wraps the model's own CasADi Functions — ``ode`` (ẋ), ``out`` (y) and the exact
Jacobians (A, B, C, D) of ``model.derived`` — without building anything of its own, so the system is the same model that
``hydrogrip simulate`` integrates and that :func:`hydrogrip.controllers.linearize.linearize` linearises.

Signal names are the model's names with dots made underscores (``motor.omega`` → ``motor_omega``:
python-control reserves ``.`` for ``subsystem.signal``), so the system connects by name in
:func:`control.interconnect`. Its ``params`` are every model parameter by its model name
(``"pump.K_leak"``, SI), overridable per call (``params={"pump.K_leak": 3e-13}``) in
:func:`control.input_output_response`, :func:`control.find_eqpt` and :func:`control.linearize`.
:meth:`PlantIOSystem.linearize` uses the exact Jacobians (no finite differences), so
``control.linearize(sys, x, u)`` equals the native linearisation to round-off.
"""

from __future__ import annotations

import numpy as np

from hydrogrip.controllers._lazy import lazy_module
from hydrogrip.controllers.linearize import signal_name
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

__all__ = ["control", "plant_iosys"]

control = lazy_module("control")


def _system_class():
    """The subclass is created on first use (python-control is imported lazily)."""
    global _PlantIOSystem
    if _PlantIOSystem is not None:
        return _PlantIOSystem

    class PlantIOSystem(control.NonlinearIOSystem):
        """A :class:`control.NonlinearIOSystem` of a :class:`PlantModel`, with exact linearisation.

        Attributes: ``model`` (the PlantModel), ``units`` (signal name → SI unit, for states, inputs and
        outputs), ``model_names`` (signal name → model name).
        """

        def linearize(self, x0, u0=None, t=0, params=None, eps=None, copy_names=False, **kwargs):
            """Exact linearisation at ``(x0, u0)`` with the model's CasADi Jacobians (``eps`` is ignored:
            nothing is differenced). Same conventions as :meth:`control.NonlinearIOSystem.linearize`
            (``x0`` may be an ``OperatingPoint``; ``copy_names`` keeps this system's signal names)."""
            if isinstance(x0, control.OperatingPoint):
                u0 = x0.inputs if u0 is None else u0
                x0 = x0.states
            elif u0 is None:
                u0 = 0
            x0 = _vector(x0, self.nstates, "x0")
            u0 = _vector(u0, self.ninputs, "u0")
            self._update_params(params)
            A, B, C, D = (np.asarray(M, dtype=float) for M in
                          self.model.derived.jacobians(x0, u0, _param_vector(self.model, self._current_params)))
            linsys = control.StateSpace(A, B, C, D, self.dt, remove_useless_states=False)
            if copy_names:
                linsys._copy_names(self, prefix_suffix_name="linearized")
            return control.StateSpace(linsys, **kwargs)

    _PlantIOSystem = PlantIOSystem
    return PlantIOSystem


_PlantIOSystem = None


def _vector(v, n: int, what: str) -> np.ndarray:
    """A length-n float vector from a scalar (broadcast) or an array of n values."""
    a = np.asarray(v, dtype=float).ravel()
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        from hydrogrip.dynamics.errors import InputError

        raise InputError(f"{what} has {a.size} values; the plant has {n}")
    return a


def _param_vector(model: PlantModel, params: dict) -> np.ndarray:
    """The model's parameter vector with ``{model name: SI value}`` (unknown names: InputError)."""
    return model.param_vector(params)


def plant_iosys(model: PlantModel | None = None, *, fidelity: str | Fidelity = "standard",
                params: PlantParams | None = None, object: str | None = None, name: str = "plant"):
    """The plant as a :class:`control.NonlinearIOSystem` (continuous time, SI units).

    Parameters
    ----------
    model : PlantModel, optional
        The model to wrap; default: one built from ``fidelity``, ``params`` and ``object``.
    fidelity : str or Fidelity
        A rung name (``minimal``, ``standard``, ``full``) or a :class:`Fidelity` (when ``model`` is None).
    params : PlantParams, optional
        Plant parameters (when ``model`` is None; default :class:`PlantParams`).
    object : str, optional
        The object level (``none``, ``weight-contact``, …) when building from a rung name.
    name : str
        The system's name (the prefix in ``interconnect``).

    Returns
    -------
    PlantIOSystem (a control.NonlinearIOSystem)
        ``states``, ``inputs``, ``outputs``: the model's variables with ``.`` → ``_``; their SI units are in
        ``sys.units`` (e.g. ``units["i_cmd"] == "A"``, ``units["dp"] == "Pa"``, ``units["theta"] == "rad"``).
        Inputs: the actuator ``i_cmd`` [A] (or ``u`` [V] with ``motor=rl``), ``F_d`` [N] (downward force on
        the object) and, with n fingers, ``F_h`` [N]. ``params``: ``{model parameter name: SI value}`` (the
        model's nominal values). ``updfcn(t, x, u, params)`` is the model's ``ode``, ``outfcn`` its ``out``.

    The oil in the circuit is conserved (output ``oil_total``), so the full-state Jacobian A is singular;
    :func:`hydrogrip.controllers.linearize.linearize` gives the reduced minimal realisation.

    **Equilibria with** :func:`control.find_eqpt`. The steady states form a one-parameter family (one per
    amount of oil), so a well-posed call fixes the oil and drops one of the volume rates (which repeats the
    others). Two ways:

    * fix the reservoir volume: ``ix=[iV]`` and ``idx`` = every state but ``iV`` (``iV =
      sys.state_labels.index("reservoir_V")``), with an output constraint such as θ:
      ``find_eqpt(sys, x0, u0, y0=y0, ix=[iV], iu=[iF_d], iy=[iθ], idx=...)``;
    * with every input given and **no output** to hold, constrain the conserved oil itself:
      ``iy=[sys.output_labels.index("oil_total")]`` with ``y0[that] =`` the oil of ``x0``, ``iu`` = every input,
      ``idx`` = every state but ``iV``.

    Do not pass an empty list (``iy=[]``, ``ix=[]``, ``idx=[]``): python-control 0.10's ``find_operating_point``
    checks these index lists with ``min(...)``, which raises ``ValueError: min() arg is an empty sequence``
    before it evaluates this system (only ``iu`` is guarded); ``None`` means "all outputs/derivatives" there,
    not "none", so the oil constraint above is the way to ask for no output
    (``tests/test_iosys.py::test_find_eqpt_without_output_constraint``).
    """
    if model is None:
        fid = fidelity if isinstance(fidelity, Fidelity) else \
            Fidelity.named(fidelity, **({"object": object} if object else {}))
        model = PlantModel(fid, params or PlantParams())
    nominal = {n: float(v) for n, v in zip(model.param_names, model.p_nominal)}
    ode, out = model.ode, model.out
    cache = {"key": None, "p": None}

    def pvec(params):
        # the parameter vector of a call (python-control passes the merged dict each time); cached
        key = tuple(sorted(params.items())) if params else ()
        if key != cache["key"]:
            cache["p"] = _param_vector(model, params or {})
            cache["key"] = key
        return cache["p"]

    def updfcn(t, x, u, params):
        return np.asarray(ode(x, u, pvec(params))).ravel()

    def outfcn(t, x, u, params):
        return np.asarray(out(x, u, pvec(params))).ravel()

    cls = _system_class()
    states = [signal_name(n) for n in model.state_names]
    inputs = [signal_name(n) for n in model.input_names]
    outputs = [signal_name(n) for n in model.output_names]
    sys = cls(updfcn, outfcn, params=nominal, states=states, inputs=inputs, outputs=outputs, name=name, dt=0)
    sys.model = model
    sys.units = {}
    sys.model_names = {}
    for seq in (model.states, model.inputs, model.outputs):
        for v in seq:
            sys.units[signal_name(v.name)] = v.unit
            sys.model_names[signal_name(v.name)] = v.name
    return sys
