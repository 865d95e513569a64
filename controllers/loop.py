"""Closed-loop simulation: the discrete controller of :mod:`.control_law` on the plant, ZOH between samples.

Two engines, one controller law (the same CasADi ``update`` Function):

``fixed`` (default)
    With automatic substeps (the default) the run goes in chunks, and after each chunk the RK4 error of every
    8th sample, of the samples after a reference or disturbance change, of the samples where the states moved
    fast and of the chunk's last sample is estimated by step doubling; from the first estimate over
    ``LoopOptions.tol`` the run is repeated with more substeps, which come back down once the chunk's estimates
    are small (:func:`_adaptive_fixed`; the result's ``stats`` say what it did: ``substeps_start``,
    ``substeps_max``, ``substep_changes``, ``error_estimate_max``, ``estimated_samples``). On ``disturbance``
    (5000 samples, 2 substeps, CPU time of the loop, min of 11): 0.053 s without error control, 0.078–0.089 s
    estimating inside every sample (the earlier form), 0.064–0.067 s after the fact on 706 of the 5000 samples.
    One CasADi Function for one sample — measure, controller update, output row, then the plant over
    the sample with the command held, by ``substeps`` classical RK4 steps — repeated over the horizon
    in a single call, with no Python per sample. The sample is one gcc-compiled C function, so the run
    costs what the model's arithmetic costs (without gcc: CasADi's virtual machine). The number of RK4
    substeps comes from the spectral radius ρ of the plant Jacobian at the start, ``h ρ ≤ 1.7``
    (RK4 is stable to 2.78; the fastest mode is the drive's current loop, which settles within a sample).
    Outer angle gains and every reference/disturbance are run-time inputs, so a gain sweep reuses one
    compiled Function and evaluates many gain pairs in one ``map`` call.
``stepper``
    A Python loop over samples with :class:`hydrogrip.dynamics.simulate.Stepper` (variable-step CVODES
    with tolerances, ZOH input) — the reference that ``fixed`` is checked against in the tests.

With gcc, the whole run is one C loop over samples (:class:`HorizonLoop`) around the compiled sample,
called on the numpy arrays (also per gain pair in :func:`run_batch`); without gcc, CasADi's ``mapaccum``
of the interpreted sample.

The compiled sample is built by gcc once and kept in the disk cache (:mod:`hydrogrip.dynamics.compiled`).
The two engines agree to 1e-4 of the response (tests/controllers/test_control_law.py). What each engine
costs per sample, and what the earlier forms of the loop cost: benchmarks/README.md, "Timing notes".
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hydrogrip.dynamics.errors import InputError, SolverError
from hydrogrip.dynamics.compiled import HorizonLoop  # noqa: F401  (the C loop over a horizon; was here)
from hydrogrip.dynamics.simulate import (InputSchedule, SimOptions, SimResult, Stepper, check_domain, check_horizon,
                                         state_bounds)

from hydrogrip.dynamics.components.sensors import encoder_speed

from .control_law import LOG_NAMES, Controller, ControllerState

__all__ = ["ENGINES", "CHUNK", "ESTIMATE_EVERY", "ESTIMATE_AFTER_CHANGE", "FAST_CHANGE", "LoopOptions",
           "ClosedLoopResult", "auto_substeps", "NOISE_ROWS", "READOUT_MEMORY", "READOUT_NAMES", "noisy_readout",
           "sensor_value", "loop_sizes", "readout_inputs", "rk4_step_function", "control_function",
           "sample_function", "horizon_loop", "loop_function", "sample_inputs", "held_before", "run_closed_loop",
           "sample_error_function", "estimate_flags", "run_batch"]

ENGINES = ("fixed", "stepper")

#: samples per call of the compiled horizon loop under error control: a failed estimate costs at most the
#: rest of one chunk (the whole rest of the horizon before), and the substeps may come down at a chunk's end
CHUNK = 500
#: the error control estimates every ``ESTIMATE_EVERY``-th sample, the ``ESTIMATE_AFTER_CHANGE`` samples from a
#: change of the reference or a disturbance input, the last sample of every chunk, and every sample whose
#: states moved by more than ``FAST_CHANGE`` of (|x| + nominal) (contact made or lost, the relief valve
#: opening, a drop: the events the schedule does not announce)
ESTIMATE_EVERY = 8
ESTIMATE_AFTER_CHANGE = 16
FAST_CHANGE = 0.02


@dataclass(frozen=True)
class LoopOptions:
    """How a closed loop is integrated.

    Attributes
    ----------
    engine : {"fixed", "stepper"}
    substeps : int or None
        RK4 steps per controller sample (``fixed``); None: from the spectral radius at the start.
    compiled : {"auto", True, False}
        JIT-compile the plant's ``ode`` with gcc (``fixed``); ``auto`` uses gcc when it is on PATH.
    sim : SimOptions
        Solver options of the ``stepper`` engine.
    """

    engine: str = "fixed"
    substeps: int | None = None
    compiled: object = "auto"
    sim: SimOptions = field(default_factory=lambda: SimOptions(rtol=1e-8, atol=1e-10))
    #: local error per sample allowed by the error control of ``fixed`` with automatic substeps, relative to
    #: ``|x| + nominal`` of each state (see :func:`run_closed_loop`)
    tol: float = 1e-2
    #: largest number of RK4 substeps the error control may reach before it reports a failure
    max_substeps: int = 1024
    #: ``(substeps, samples)`` or None: with ``substeps`` given (``fixed``), this many RK4 substeps over the
    #: ``samples`` samples from the start and from each change of a reference or disturbance input — the steps
    #: the schedule announces, where a fixed step's error is born (on ``disturbance`` the first ~10 samples
    #: after each edge of the push set the run's error: 6.1e-6 of the range at 2 substeps, 8.7e-7 with
    #: ``refine=(4, 16)``; docs/model.md §7). The rest of the run keeps ``substeps``.
    refine: tuple | None = None

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise InputError(f"closed-loop engine '{self.engine}' is unknown (valid: {', '.join(ENGINES)})")
        # the ranges of the one declaration (dynamics/quantities.py; simulate --substeps uses the same)
        from hydrogrip.dynamics.quantities import QUANTITIES as Q

        def whole(key, v, where):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InputError(Q[key].message(where, v, reason="is not a whole number"))
            Q[key].check(v, where)

        if self.substeps is not None:
            whole("substeps", self.substeps, "substeps")
        if self.compiled not in ("auto", True, False):
            raise InputError(f"compiled = {self.compiled!r} must be 'auto', True or False")
        Q["loop_tol"].check(self.tol, "tol")
        whole("max_substeps", self.max_substeps, "max_substeps")
        if self.refine is not None:
            if not (isinstance(self.refine, tuple) and len(self.refine) == 2):
                raise InputError(f"refine = {self.refine!r} must be (substeps, samples), whole numbers "
                                 f"in {Q['substeps'].range_text()} and {Q['refine_samples'].range_text()}")
            whole("substeps", self.refine[0], "refine substeps")
            whole("refine_samples", self.refine[1], "refine samples")
            if self.engine != "fixed" or self.substeps is None:
                raise InputError("refine needs engine='fixed' with substeps given (the error control chooses its own)")


@dataclass
class ClosedLoopResult:
    """A closed-loop trajectory on the sample grid: the plant's :class:`SimResult` plus controller signals.

    ``signals`` maps names to arrays over ``result.t``: ``theta_ref`` [rad] (after the prefilter),
    ``theta_ref_raw`` [rad] (the schedule's), ``P_ff`` [Pa], ``kp``, ``ki``,
    every controller log (:data:`~.control_law.LOG_NAMES`: ``P_ref`` [Pa], ``i_cmd`` [A], ...) and every
    plant input other than the actuator (``F_d`` [N], ``F_h`` [N]).

    Row k of ``result`` holds the state at ``t_k``, the input held over ``[t_k, t_k+1)`` and the outputs
    at ``t_k`` with the input held before (row k − 1's; the controller's initial command at k = 0): the
    outputs are what the controller measured, the left limit at each command change.
    """

    result: SimResult
    signals: dict
    stats: dict


# ---------------------------------------------------------------------------------------------
def _want_compiled(flag) -> bool:
    if flag == "auto":
        return shutil.which("gcc") is not None
    return bool(flag)


def auto_substeps(model, x0, u0, dt: float, p=None, z_max: float = 1.7) -> int:
    """RK4 substeps per sample so that h·ρ(∂f/∂x) ≤ z_max at (x0, u0)."""
    p = model.p_nominal if p is None else p
    rho = float(np.max(np.abs(np.linalg.eigvals(np.asarray(model.derived.state_jacobian(x0, u0, p))))))
    return int(min(max(1, math.ceil(dt * rho / z_max)), 10000))


def _other_inputs(model):
    act = model.index("u", model.actuator)
    return act, [n for i, n in enumerate(model.input_names) if i != act]


#: level ``noisy`` of the sensors: rows the loop appends to the reference table (bend noise [rad], pressure
#: noise [Pa]), to the controller state (the shaft angle φ [rad] and the true speed ω [rad/s] at the last sample,
#: for the encoder) and to the log (the readings the law saw: θ [rad], Δp [Pa], ω [rad/s])
NOISE_ROWS, READOUT_MEMORY = 2, 2
#: names of the extra log rows of a loop with the noisy read-out (signals of :class:`ClosedLoopResult`)
READOUT_NAMES = ("theta_sampled", "dp_sampled", "omega_sampled")


def noisy_readout(model) -> bool:
    """True when the model's sensors are at level ``noisy``: the loop applies the sampled read-out."""
    return getattr(model.fidelity, "sensors", "ideal") == "noisy"


def sensor_value(model, name: str, p=None) -> float:
    """A sensor parameter [SI]: from the parameter vector ``p`` when it is one of the model's symbols (the lags),
    else from the model's parameter set (the read-out's noise and encoder, which no equation uses)."""
    full = "sensor." + name
    if p is not None and full in model.param_names:
        return float(np.ravel(p)[model.index("p", full)])
    return float(getattr(model.params.sensor, name))


def loop_sizes(model) -> tuple[int, int]:
    """(size of the loop's carried controller state, rows of its reference table) for this model."""
    if noisy_readout(model):
        return ControllerState.SIZE + READOUT_MEMORY, 4 + NOISE_ROWS
    return ControllerState.SIZE, 4


def readout_inputs(model, ctrl: Controller, x0, xc, ref, W, p, seed: int = 0):
    """The loop's carried state and reference table with the noisy read-out's rows (unchanged without it):
    ``(xc_loop, ref_loop)``. The noise is :func:`~hydrogrip.dynamics.components.sensors.noise_table` of
    ``seed`` at the run's sample instants with the sensor parameters of ``p``; the encoder starts at the
    seed's sub-count phase with the speed of ``x0``."""
    if not noisy_readout(model):
        return np.asarray(xc, dtype=float), ref
    from hydrogrip.dynamics.components.sensors import encoder_quantum, noise_table

    sp = lambda n: sensor_value(model, n, p)  # noqa: E731
    N = ref.shape[1]
    table, phase = noise_table(N, ctrl.dt, sp("sigma_theta"), sp("tau_theta"), sp("sigma_p"), sp("tau_p"), seed)
    act, others = _other_inputs(model)
    u = np.zeros(len(model.inputs))
    u[act] = float(np.ravel(xc)[2])
    for k, n in enumerate(others):
        u[model.index("u", n)] = W[k, 0] if W.size else 0.0
    om0 = float(np.asarray(model.out(x0, u, p)).ravel()[model.index("y", "omega")])
    phi0 = phase * encoder_quantum(sp("counts_per_rev"))
    xc_loop = np.r_[np.asarray(xc, dtype=float), phi0 - ctrl.dt * om0, om0]
    return xc_loop, np.vstack([ref, table])


def rk4_step_function(model) -> ca.Function:
    """One classical RK4 step ``(x, u, p, h) -> x_next`` of the plant (the model's own, :attr:`derived`)."""
    return model.derived.rk4_step


def control_function(model, ctrl: Controller) -> ca.Function:
    """Measurement, controller update and output row of one sample:
    ``(x, xc, ref, w, w_prev, p) -> (xc_next, log, u, y)``.

    ``u`` is the plant input held over the sample (the new current command and the other inputs
    ``w``); ``y`` is the plant's output at the sample's start with the input held *before* it (the
    previous command and ``w_prev``) — the classical sampled-data order: sample, compute, then apply.
    ``y`` is what the controller measures and the row of the result's output table: the left limit at an
    input change, the convention of :func:`~hydrogrip.dynamics.simulate.simulate` at an input breakpoint,
    so a replay of the loop's input record reports the same rows even where an output feeds through from
    an input (Δp from the current and the push on the quasi-static rung, the contact forces from the push).
    """
    nu = len(model.inputs)
    act, others = _other_inputs(model)
    nxc, nref = loop_sizes(model)
    X, XC = ca.MX.sym("x", model.n_states), ca.MX.sym("xc", nxc)
    R, W, P = ca.MX.sym("ref", nref), ca.MX.sym("w", len(others)), ca.MX.sym("p", model.p.numel())
    WP = ca.MX.sym("w_prev", len(others))

    def u_of(i, W):
        parts, k = [], 0
        for j in range(nu):
            if j == act:
                parts.append(i)
            else:
                parts.append(W[k])
                k += 1
        return ca.vertcat(*parts)

    y = model.out(X, u_of(XC[2], WP), P)
    meas = ca.vertcat(*(y[model.index("y", n)] for n in ("theta_meas", "dp_meas", "omega")))
    if nxc == ControllerState.SIZE:
        xc_n, i_cmd, log = ctrl.update(XC, meas, R)
    else:
        # sensors=noisy: the sampled read-out (dynamics/components/sensors.py) — the run's noise table on the
        # bend and pressure readings, and the shaft speed from the encoder's count difference over the sample,
        # the shaft angle carried in the loop's memory [φ, ω] of the last sample (trapezoidal rule on ω)
        SZ = ControllerState.SIZE
        phi_prev, om_prev = XC[SZ], XC[SZ + 1]
        om = meas[2]
        phi = phi_prev + 0.5 * ctrl.dt * (om_prev + om)
        om_enc = encoder_speed(phi_prev, phi, model.params.sensor.counts_per_rev, ctrl.dt)
        meas = ca.vertcat(meas[0] + R[4], meas[1] + R[5], om_enc)
        xc_n, i_cmd, log = ctrl.update(XC[:SZ], meas, R[:4])
        xc_n = ca.vertcat(xc_n, phi, om)
        log = ca.vertcat(log, meas)
    u = u_of(i_cmd, W)
    return ca.Function("control", [X, XC, R, W, WP, P], [xc_n, log, u, y],
                       ["x", "xc", "ref", "w", "w_prev", "p"], ["xc_next", "log", "u", "y"])


def _hoisted_step(model, P):
    """``step(x, u, p, h)``: the RK4 step with the plant's parameter-only subexpressions of ``P`` computed once,
    outside it (``model.derived.ode_hoisted`` / ``rk4_step_q``; bit for bit the plain step)."""
    Q, stepq = model.derived.ode_hoisted[0](P), model.derived.rk4_step_q
    return lambda x_, u_, p_, h_: stepq(x_, u_, p_, Q, h_)


def sample_function(model, ctrl: Controller, substeps: int, compiled: bool, estimate: float | None = None) -> ca.Function:
    """One controller sample ``(x, xc, ref, w, w_prev, p) -> (x_next, xc_next, log, u, y)``: the control
    function, then ``substeps`` RK4 steps with the input held.

    With ``compiled`` the whole sample is one gcc-compiled C function (once per model, controller law and
    substep count; the RK4 step is a C function called ``substeps`` times, so the code does not grow with
    them). Compiling the pieces separately and composing them in CasADi's MX virtual machine cost ~4 µs
    of interpreter work per sample, more than the standard rung's arithmetic (4 RK4 stages × 0.7 µs).
    The plant's parameter-only subexpressions are computed once per sample (``model.derived.ode_hoisted``,
    bit for bit the same step): on ``disturbance`` (standard rung, weight-contact, 2 substeps) the bare C
    loop's CPU time went 9.43 → 7.88 µs per sample (min of 40, shared machine)."""
    if compiled:
        return _compiled_sample(model, ctrl, substeps, estimate)[0]
    C = control_function(model, ctrl)
    X, XC = ca.MX.sym("x", model.n_states), ca.MX.sym("xc", C.size1_in(1))
    R, W, P = ca.MX.sym("ref", C.size1_in(2)), ca.MX.sym("w", C.size1_in(3)), ca.MX.sym("p", model.p.numel())
    WP = ca.MX.sym("w_prev", C.size1_in(3))
    xc_n, log, u, y = C(X, XC, R, W, WP, P)
    h = ctrl.dt / substeps
    # the plant's parameter-only subexpressions once per sample, not at each of the 4·substeps right-hand sides
    # (bit for bit the same step; on the standard rung about a fifth of a sample's arithmetic)
    step = _hoisted_step(model, P)
    x = X
    done = 0
    if estimate is not None:
        # step doubling on the sample's first substeps: two steps of h against one of 2h (one step of h
        # against two of h/2 when the sample has one substep); Richardson: the error of the pair of small
        # steps is their difference / 15, and the sample's error about that times the number of pairs in it
        if substeps >= 2:
            x = step(step(X, u, P, h), u, P, h)
            coarse, fine, pairs, done = step(X, u, P, 2 * h), x, substeps / 2.0, 2
        else:
            coarse = step(X, u, P, h)
            fine = step(step(X, u, P, h / 2), u, P, h / 2)
            x, pairs, done = coarse, 16.0, 1
        nominal = ca.DM([v.nominal for v in model.states])
        # states that feed nothing back (accumulated slip distances) do not set the step
        weight = ca.DM([0.0 if v.name.endswith(".slip") else 1.0 for v in model.states])
        scale = estimate * (ca.fabs(fine) + nominal)
        err = pairs * ca.mmax(weight * ca.fabs(fine - coarse) / (15.0 * scale))
        log = ca.vertcat(log, err)
    for _ in range(substeps - done):
        x = step(x, u, P, h)
    return ca.Function("hydrogrip_loop_sample", [X, XC, R, W, WP, P], [x, xc_n, log, u, y],
                       ["x", "xc", "ref", "w", "w_prev", "p"], ["x_next", "xc_next", "log", "u", "y"])


def _compiled_sample(model, ctrl: Controller, substeps: int, estimate: float | None = None):
    """The sample compiled once per (model, controller law, substeps), with the horizon loop in the same
    library: ``(casadi.external of the sample, HorizonLoop)``, cached on the model (:attr:`derived`)."""
    def build():
        H = HorizonLoop(sample_function(model, ctrl, substeps, False, estimate))
        return ca.external(H.f.name(), H.lib_path), H
    return model.derived.get(("closed_loop_sample", _law_key(ctrl), substeps, estimate), build)


def horizon_loop(model, ctrl: Controller, substeps: int, estimate: float | None = None) -> HorizonLoop:
    """The compiled C loop over a whole run (the same library as the compiled :func:`sample_function`)."""
    return _compiled_sample(model, ctrl, substeps, estimate)[1]


def _law_key(ctrl: Controller):
    return (ctrl.pressure, ctrl.params, ctrl.anti_windup, ctrl.feedforward, ctrl.friction_ff, ctrl.structure)


def loop_function(model, ctrl: Controller, n_samples: int, substeps: int, compiled: bool,
                  estimate: float | None = None) -> ca.Function:
    """``mapaccum`` of :func:`sample_function` over ``n_samples`` (cached on the model per controller law)."""
    def build():
        S = sample_function(model, ctrl, substeps, compiled, estimate)
        return S.mapaccum("closed_loop", n_samples, 2)  # accumulates x and xc; log, u, y stacked per sample
    return model.derived.get(("closed_loop", _law_key(ctrl), n_samples, substeps, compiled, estimate), build)


# ---------------------------------------------------------------------------------------------
def sample_inputs(model, ctrl: Controller, schedule: InputSchedule, n_samples: int):
    """Per-sample reference table (4 × N) and other plant inputs (n_w × N) from a schedule."""
    act, others = _other_inputs(model)
    allowed = set(others) | {"theta_ref"}
    bad = set(schedule.spec) - allowed
    if bad:
        raise InputError(f"closed-loop schedule has unknown signal(s) {', '.join(sorted(bad))} "
                         f"(known: {', '.join(sorted(allowed))}; the controller drives '{model.actuator}')")
    if "theta_ref" not in schedule.spec:
        raise InputError("closed-loop schedule needs 'theta_ref' [rad]")
    t = np.arange(n_samples) * ctrl.dt
    ref = ctrl.reference_table(schedule.values("theta_ref", t)).T
    W = np.array([schedule.values(n, t) for n in others]).reshape(len(others), n_samples)
    return t, ref, W


def held_before(W) -> np.ndarray:
    """The non-actuator inputs held before each sample (column k − 1; column 0 for the first sample)."""
    W = np.asarray(W, dtype=float)
    return np.column_stack([W[:, :1], W[:, :-1]]) if W.shape[1] else W


def run_closed_loop(model, ctrl: Controller, x0, xc0: ControllerState, schedule, t_end: float,
                    options: LoopOptions | None = None, p=None, seed: int = 0) -> ClosedLoopResult:
    """Simulate the controller on the plant from ``(x0, xc0)`` over ``[0, t_end]``.

    Parameters
    ----------
    model : PlantModel
    ctrl : Controller
    x0 : array
        Initial plant state (SI).
    xc0 : ControllerState
        Initial controller state (:meth:`Controller.steady_state` for a bumpless start).
    schedule : InputSchedule or dict
        ``theta_ref`` [rad] and the plant's non-actuator inputs (``F_d`` [N], ``F_h`` [N]) as
        piecewise-constant signals; they are sampled at the controller rate.
    t_end : float
        Horizon [s]; rounded to whole samples.
    options : LoopOptions
    p : array, optional
        Plant parameter vector (the controller keeps its nominal feedforward).
    seed : int
        Seed of the measurement noise and the encoder's phase when the sensors are ``noisy``
        (:func:`readout_inputs`; the same seed gives the same run); unused otherwise.

    Returns
    -------
    ClosedLoopResult
        The plant's trajectory on the sample grid (``result``, a :class:`SimResult`) and the controller's
        signals by name (``signals``: ``P_ref`` [Pa], ``i_cmd`` [A], …), engine statistics in ``stats``.

    Raises
    ------
    InputError
        A horizon, option or schedule entry outside its range, or an input the plant does not have.
    SolverError
        A state left its declared domain during the run (e.g. the reservoir ran empty), with the time.

    Examples
    --------
    A bumpless hold at 60° on the 2 kg weight contact, then a 20 N downward push at 0.5 s: the bend stays put
    until the push, dips, and the integral action starts pulling it back.

    >>> import math
    >>> from hydrogrip.controllers import AngleGains, Controller, PressureGains, run_closed_loop
    >>> from hydrogrip.dynamics.plant import Fidelity, PlantModel
    >>> model = PlantModel(Fidelity.named("standard", object="weight-contact"))
    >>> ctrl = Controller(model, AngleGains(kp=1.49e6, ki=1.96e5), PressureGains(kp=1.29e-6, ki=1.46e-7))
    >>> theta = math.radians(60.0)
    >>> x0, u0 = model.operating_point(theta)
    >>> xc0 = ctrl.steady_state(x0, u0, theta)
    >>> r = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": theta, "F_d": [(0.0, 0.0), (0.5, 20.0)]}, 5.0)
    >>> th, t = r.result.output("theta"), r.result.t
    >>> bool(abs(th[t < 0.5] - theta).max() < 1e-9)
    True
    >>> dip = th.min() - theta
    >>> bool(dip < 0 and abs(th[-1] - theta) < abs(dip))
    True
    """
    options = options or LoopOptions()
    check_horizon(t_end)
    sched = schedule if isinstance(schedule, InputSchedule) else InputSchedule(schedule)
    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    N = max(1, int(round(t_end / ctrl.dt)))
    t_setup = time.perf_counter()
    t, ref, W = sample_inputs(model, ctrl, sched, N)
    xc, ref = readout_inputs(model, ctrl, x0, xc0.vector(), ref, W, p, seed)
    stats: dict = {"engine": options.engine, "rate_hz": ctrl.params.rate_hz, "n_samples": N}
    if noisy_readout(model):
        stats["noise_seed"] = int(seed)
    if options.engine == "fixed":
        compiled = _want_compiled(options.compiled)
        act = model.index("u", model.actuator)
        u_start = np.zeros(len(model.inputs))
        u_start[act] = xc[2]
        _, others = _other_inputs(model)
        for k, n in enumerate(others):
            u_start[model.index("u", n)] = W[k, 0]
        adaptive = options.substeps is None
        nsub = options.substeps or auto_substeps(model, x0, u_start, ctrl.dt, p)
        if compiled:  # compile (or load) the first sample function (and the error estimate) before the clock starts
            horizon_loop(model, ctrl, nsub, None)
            if options.refine is not None:
                horizon_loop(model, ctrl, options.refine[0], None)
            if adaptive:
                _sample_errors(model, ctrl, nsub, options.tol, x0[None, :], x0[None, :], u_start[None, :], p, True)
        setup = time.perf_counter() - t_setup
        t0 = time.perf_counter()
        if adaptive:
            Xn, LOG, U, Y, ctl = _adaptive_fixed(model, ctrl, nsub, x0, xc, ref, W, p, compiled, options, T_dt=ctrl.dt)
            nsub = ctl["substeps"]
        elif options.refine is not None:
            Xn, LOG, U, Y, ctl = _refined_run(model, ctrl, nsub, options.refine, x0, xc, ref, W, p, compiled)
        else:
            Xn, _, LOG, U, Y = _fixed_run(model, ctrl, nsub, x0, xc, ref, W, held_before(W), p, compiled, None)
            ctl = {"error_control": "off (substeps fixed by the caller)"}
        solve = time.perf_counter() - t0
        X = np.vstack([x0, Xn])
        stats.update(ctl)
        stats.update(substeps=nsub, compiled=compiled, rhs=ctl.get("rhs", 4 * nsub * N))
    else:
        stepper = Stepper(model, ctrl.dt, options.sim, p=p)
        setup = time.perf_counter() - t_setup
        t0 = time.perf_counter()
        X = np.empty((N + 1, model.n_states))
        X[0] = x0
        U = np.empty((N, len(model.inputs)))
        LOG = np.empty((N, len(LOG_NAMES) + (len(READOUT_NAMES) if noisy_readout(model) else 0)))
        Y = np.empty((N, len(model.outputs)))
        act, others = _other_inputs(model)
        wi = [model.index("u", n) for n in others]
        u = np.zeros(len(model.inputs))
        u[wi] = W[:, 0]
        CF = control_function(model, ctrl) if noisy_readout(model) else None
        WP = held_before(W)
        for k in range(N):
            if CF is not None:   # the loop's own control function: the same read-out as the fixed engine
                xc_n, log, u_k, y_k = CF(X[k], xc, ref[:, k], W[:, k], WP[:, k], p)
                xc = np.asarray(xc_n).ravel()
                U[k], Y[k], LOG[k] = np.asarray(u_k).ravel(), np.asarray(y_k).ravel(), np.asarray(log).ravel()
                X[k + 1] = stepper.step(X[k], U[k], t[k])
                continue
            u[act] = xc[2]
            Y[k] = np.asarray(model.out(X[k], u, p)).ravel()      # with the input held before (left limit)
            u[wi] = W[:, k]
            meas = ctrl.measure(Y[k])
            xc_n, i_cmd, log = ctrl.update(xc, meas, ref[:, k])
            xc = np.asarray(xc_n).ravel()
            u[act] = float(i_cmd)
            U[k] = u
            LOG[k] = np.asarray(log).ravel()
            X[k + 1] = stepper.step(X[k], u, t[k])
        solve = time.perf_counter() - t0
        stats.update(stepper.counts, solver=options.sim.solver, rtol=options.sim.rtol)
    T = np.arange(N + 1) * ctrl.dt
    check_domain(model, X, T, p)
    U = np.vstack([U, U[-1:]])
    Y = np.vstack([Y, np.asarray(model.out(X[-1], U[-1], p)).ravel()])
    if not np.all(np.isfinite(Y)):
        k = int(np.argmax(~np.all(np.isfinite(Y), axis=1)))
        raise SolverError(f"the closed loop produced NaN at t = {T[k]:.6g} s", t=float(T[k]), reason="non-finite output")
    stats.update(wall_setup_s=setup, wall_solve_s=solve)
    res = SimResult(model.states, model.inputs, model.outputs, T, X, U, Y, dict(stats))
    raw = np.asarray(sched.values("theta_ref", t), dtype=float).ravel()
    sig = {"theta_ref": np.r_[ref[0], ref[0, -1]], "theta_ref_raw": np.r_[raw, raw[-1]], "P_ff": np.r_[ref[1], ref[1, -1]],
           "kp": np.r_[ref[2], ref[2, -1]], "ki": np.r_[ref[3], ref[3, -1]]}
    LOG = np.vstack([LOG, LOG[-1:]])
    for j, n in enumerate(LOG_NAMES):
        sig[n] = LOG[:, j]
    if noisy_readout(model):
        for j, n in enumerate(READOUT_NAMES):
            sig[n] = LOG[:, len(LOG_NAMES) + j]
    for n in _other_inputs(model)[1]:
        sig[n] = res.input(n)
    return ClosedLoopResult(res, sig, stats)


def _fixed_run(model, ctrl, nsub, x0, xc, ref, W, WP, p, compiled, estimate):
    """One ``fixed`` run from (x0, xc) over the columns of ref/W: ``(X, XC, LOG, U, Y)``, each N × size."""
    if compiled:
        return horizon_loop(model, ctrl, nsub, estimate)(x0, xc, ref, W, WP, p)
    F = loop_function(model, ctrl, ref.shape[1], nsub, False, estimate)
    outs = F(x0, xc, ref, W, WP, p)
    return tuple(np.asarray(o).T for o in outs)


def _refined_run(model, ctrl, nsub, refine, x0, xc, ref, W, p, compiled):
    """The ``fixed`` engine with ``refine = (m, K)``: ``m`` substeps over the ``K`` samples from the start and from
    each change of a reference or disturbance column (:func:`estimate_flags`), ``nsub`` elsewhere; one compiled
    loop call per stretch. Returns ``(X, LOG, U, Y, stats)``."""
    m, K = refine
    N = ref.shape[1]
    WP = held_before(W)
    fine = estimate_flags(ref[:4], W, every=N + 1, after=K)   # not the noise rows: they change every sample
    cuts = [0] + (np.flatnonzero(fine[1:] != fine[:-1]) + 1).tolist() + [N]
    parts, x, c, rhs = [], np.asarray(x0, dtype=float), np.asarray(xc, dtype=float), 0
    for a, b in zip(cuts[:-1], cuts[1:]):
        s = m if fine[a] else nsub
        Xn, XCn, LOG, U, Y = _fixed_run(model, ctrl, s, x, c, ref[:, a:b], W[:, a:b], WP[:, a:b], p, compiled, None)
        parts.append((Xn, LOG, U, Y))
        x, c = Xn[-1], XCn[-1]
        rhs += 4 * s * (b - a)
    X, LOG, U, Y = (np.vstack([pt[i] for pt in parts]) for i in range(4))
    n_fine = int(np.count_nonzero(fine))
    return X, LOG, U, Y, {"error_control": f"off (substeps fixed by the caller: {nsub}, and {m} over the {K} samples "
                                           f"after each input change, {n_fine} samples)",
                          "refine": [m, K], "refined_samples": n_fine, "rhs": rhs}


def sample_error_function(model, dt: float, substeps: int, tol: float) -> ca.Function:
    """The local RK4 error of one sample, after the fact, by step doubling over the whole sample:
    ``([x_k; x_k+1], u_k, p) -> err`` relative to ``tol`` · (|x| + nominal), max over the states that feed back
    (accumulated slip distances do not). ``substeps`` steps of h gave x_k+1; ``substeps/2`` steps of 2h from x_k
    give the coarse answer, and Richardson makes the fine answer's error their difference / 15 (one substep:
    two steps of h/2 give the fine answer, and the error of x_k+1 is 16/15 of the difference)."""
    def build():
        nx = model.n_states
        XX, U, P = ca.MX.sym("xx", 2 * nx), ca.MX.sym("u", len(model.inputs)), ca.MX.sym("p", model.p.numel())
        step = _hoisted_step(model, P)   # as in sample_function
        x0, x1 = XX[:nx], XX[nx:]
        h = dt / substeps
        nominal = ca.DM([v.nominal for v in model.states])
        weight = ca.DM([0.0 if v.name.endswith(".slip") else 1.0 for v in model.states])
        if substeps >= 2:
            other = x0
            for _ in range(substeps // 2):
                other = step(other, U, P, 2 * h)
            ref, factor = x1, 1.0 / 15.0
        else:
            other = step(step(x0, U, P, h / 2), U, P, h / 2)
            ref, factor = other, 16.0 / 15.0
        err = factor * ca.mmax(weight * ca.fabs(x1 - other) / (tol * (ca.fabs(ref) + nominal)))
        return ca.Function("hydrogrip_loop_error", [XX, U, P], [err])
    return model.derived.get(("closed_loop_error", float(dt), int(substeps), float(tol)), build)


def _sample_errors(model, ctrl, nsub, tol, X0, X1, U, p, compiled) -> np.ndarray:
    """:func:`sample_error_function` on the rows (x_k, x_k+1, u_k): compiled C over the rows with gcc."""
    F = sample_error_function(model, ctrl.dt, nsub, tol)
    XX = np.hstack([X0, X1])
    if compiled:
        from hydrogrip.dynamics.compiled import ColumnMap

        C = model.derived.get(("closed_loop_error_columns", float(ctrl.dt), int(nsub), float(tol)),
                              lambda: ColumnMap(F))
        return C(XX, U, p)[:, 0]
    return np.asarray(F.map(XX.shape[0])(XX.T, U.T, p)).ravel()


def estimate_flags(ref, W, every: int = ESTIMATE_EVERY, after: int = ESTIMATE_AFTER_CHANGE) -> np.ndarray:
    """True at the samples the schedule always has estimated: every ``every``-th sample, and the first
    ``after`` samples from the start and from each change of a reference or disturbance column."""
    N = ref.shape[1]
    flag = np.zeros(N, dtype=bool)
    flag[::every] = True
    rows = np.vstack([ref, W]) if W.size else ref
    changed = np.r_[True, np.any(rows[:, 1:] != rows[:, :-1], axis=0)]
    # sample j is flagged when a change lies in (j - after, j]: counts of changes by a cumulative sum (the
    # per-change loop cost milliseconds on a prefiltered step, whose reference changes at every sample)
    cs = np.r_[0, np.cumsum(changed)]
    j = np.arange(N)
    flag |= (cs[j + 1] - cs[np.maximum(0, j - after + 1)]) > 0
    return flag


def _adaptive_fixed(model, ctrl, nsub, x0, xc0, ref, W, p, compiled, options, T_dt):
    """The ``fixed`` engine with error control. The run goes in chunks of :data:`CHUNK` samples of the plain
    compiled loop; after each chunk the local RK4 error of the samples :func:`estimate_flags` names, of the
    chunk's last sample and of every sample whose states moved fast (:data:`FAST_CHANGE`) is estimated by step
    doubling over the sample (:func:`sample_error_function`, one C loop over those rows). From the first
    estimate over the tolerance (or a non-finite state) the run is repeated, from the last estimated sample
    that passed, with more substeps; after a chunk whose every estimate is below 1/64 of the tolerance (RK4:
    halving the substeps raises the error about 16×) the substeps are halved again, not below the start value —
    a stiff moment (a drop, the relief valve opening) no longer sets the substeps for the rest of the run.
    Returns ``(X, LOG, U, Y, stats)`` with ``substeps`` (last), ``substeps_start``, ``substeps_max``,
    ``substep_changes`` [(t [s], substeps)], ``error_estimate_max`` (relative to the tolerance, ≤ 1),
    ``estimated_samples`` and ``rhs``."""
    N = ref.shape[1]
    WP = held_before(W)
    flags = estimate_flags(ref[:4], W)   # not the noise rows of the noisy read-out
    nominal = np.array([v.nominal for v in model.states])
    weight = np.array([0.0 if v.name.endswith(".slip") else 1.0 for v in model.states])
    k, x, xc = 0, np.asarray(x0, dtype=float), np.asarray(xc0, dtype=float)
    parts, changes, err_max, rhs, n_est = [], [], 0.0, 0, 0
    start = top = nsub
    while k < N:
        n = min(CHUNK, N - k)
        Xn, XCn, LOG, U, Y = _fixed_run(model, ctrl, nsub, x, xc, ref[:, k:k + n], W[:, k:k + n], WP[:, k:k + n], p,
                                       compiled, None)
        X0 = np.vstack([x[None, :], Xn[:-1]])
        finite = np.all(np.isfinite(Xn), axis=1)
        with np.errstate(invalid="ignore", over="ignore"):
            moved = np.max(weight * np.abs(Xn - X0) / (np.abs(X0) + nominal), axis=1)
        ask = flags[k:k + n] | ~(moved <= FAST_CHANGE)
        ask[-1] = True
        ask &= finite                                  # a non-finite state fails without an estimate
        idx = np.nonzero(ask)[0]
        err = np.full(n, np.nan)
        if idx.size:
            err[idx] = _sample_errors(model, ctrl, nsub, options.tol, X0[idx], Xn[idx], U[idx], p, compiled)
        rhs += 4 * nsub * n + (2 * nsub if nsub >= 2 else 8) * int(idx.size)
        checked = ask
        bad = np.nonzero((checked & ~(err <= 1.0)) | ~finite)[0]
        if bad.size:
            j_bad = int(bad[0])
            good = np.nonzero(checked[:j_bad])[0]
            j = int(good[-1]) + 1 if good.size else 0   # keep the samples up to the last estimated one
        else:
            j = n
        if j > 0:
            parts.append((Xn[:j], LOG[:j], U[:j], Y[:j]))
            e = err[:j][checked[:j]]
            n_est += int(e.size)
            err_max = max(err_max, float(np.max(e)) if e.size else 0.0)
            x, xc = Xn[j - 1], XCn[j - 1]
        k += j
        if bad.size:
            t_bad = (k + j_bad - j) * T_dt
            e_bad = float(err[j_bad])
            if 2 * nsub > options.max_substeps:
                raise SolverError(f"the closed loop's RK4 error estimate at t = {t_bad:.6g} s is "
                                  f"{e_bad:.3g} × the tolerance {options.tol:g} with {nsub} substeps per sample, "
                                  f"and max_substeps = {options.max_substeps} allows no more (use engine='stepper')",
                                  t=float(t_bad), reason="error control: step size limit")
            # RK4's error over a sample scales as substeps⁻⁴: jump to the power of two that should meet the
            # tolerance with a margin (one recompile rather than one per doubling), at least twice as many
            want = nsub * (1.5 * e_bad) ** 0.25 if np.isfinite(e_bad) else 4.0 * nsub
            nsub = int(min(options.max_substeps, max(2 * nsub, 2 ** math.ceil(math.log2(want)))))
            top = max(top, nsub)
            changes.append((float(k * T_dt), nsub))
        elif k < N and nsub > start and np.nanmax(err) <= 1.0 / 64.0:
            nsub //= 2
            changes.append((float(k * T_dt), nsub))
    X, LOG, U, Y = (np.vstack([pt[i] for pt in parts]) for i in range(4))
    return X, LOG, U, Y, {"error_control": f"step doubling, local error <= {options.tol:g}, estimated at "
                                           f"{n_est} of {N} samples",
                          "substeps": nsub, "substeps_start": start, "substeps_max": top,
                          "substep_changes": changes, "error_estimate_max": err_max, "estimated_samples": n_est,
                          "rhs": rhs}


def run_batch(model, ctrl: Controller, x0, xc0s, schedule, t_end: float, gains, options: LoopOptions | None = None,
              p=None, seed: int = 0) -> list[dict]:
    """Run the ``fixed`` engine for many constant angle-gain pairs ``[(kp, ki), ...]`` in one CasADi call.

    ``xc0s`` is one :class:`ControllerState` per pair (or one for all). Returns per pair a dict of arrays
    ``t``, ``theta`` (mean bend, rad), ``dp`` [Pa], ``slip_margin`` [N], ``P_ref`` [Pa], ``p_sat``,
    ``theta_ref`` [rad], and ``finite`` / ``in_domain`` (no state left its declared bounds, e.g. the
    reservoir did not run empty).
    """
    options = options or LoopOptions()
    sched = schedule if isinstance(schedule, InputSchedule) else InputSchedule(schedule)
    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    N = max(1, int(round(t_end / ctrl.dt)))
    t, ref, W = sample_inputs(model, ctrl, sched, N)
    gains = np.asarray(gains, dtype=float).reshape(-1, 2)
    if np.any(gains < 0) or not np.all(np.isfinite(gains)):
        raise InputError("gains kp [Pa/rad] and ki [Pa/(rad.s)] must be finite and >= 0")
    B = gains.shape[0]
    if isinstance(xc0s, ControllerState):
        xc0s = [xc0s] * B
    ref0 = ref
    # sensors=noisy: every pair sees the same noise (seed), so the pairs differ by their gains only
    XC0 = np.column_stack([readout_inputs(model, ctrl, x0, s.vector(), ref0, W, p, seed)[0] for s in xc0s])
    ref = readout_inputs(model, ctrl, x0, xc0s[0].vector(), ref0, W, p, seed)[1]
    compiled = _want_compiled(options.compiled)
    act = model.index("u", model.actuator)
    u_start = np.zeros(len(model.inputs))
    u_start[act] = XC0[2, 0]
    nsub = options.substeps or auto_substeps(model, x0, u_start, ctrl.dt, p)
    refs = []
    for kp, ki in gains:
        r = ref.copy()
        r[2, :], r[3, :] = kp, ki
        refs.append(r)
    x0 = np.asarray(x0, dtype=float)
    if compiled:
        # one C loop per gain pair (no per-horizon mapaccum to build, no DM conversions)
        H = horizon_loop(model, ctrl, nsub)
        runs = [H(x0, XC0[:, b], refs[b], W, held_before(W), p) for b in range(B)]
        Xn, LOG, U, Yall = (np.hstack([r[j].T for r in runs]) for j in (0, 2, 3, 4))
    else:
        FB = loop_function(model, ctrl, N, nsub, compiled).map(B)
        Xn, XCn, LOG, U, Yall = FB(x0, XC0, np.hstack(refs), np.tile(W, (1, B)), np.tile(held_before(W), (1, B)), p)
        Xn, LOG, U, Yall = np.asarray(Xn), np.asarray(LOG), np.asarray(U), np.asarray(Yall)
    names = model.output_names
    iy = [names.index(n) for n in ("theta", "dp", "slip_margin")]
    slip_rows = [i for i, n in enumerate(model.state_names) if n.startswith("contact") and n.endswith(".slip")]
    out = []
    Tg = np.arange(N + 1) * ctrl.dt
    for b in range(B):
        X = np.column_stack([x0, Xn[:, b * N:(b + 1) * N]])
        Ub = U[:, b * N:(b + 1) * N]
        Ub = np.column_stack([Ub, Ub[:, -1:]])
        finite = np.all(np.isfinite(X))
        if finite:
            Y = np.column_stack([Yall[:, b * N:(b + 1) * N], np.asarray(model.out(X[:, -1], Ub[:, -1], p))])
        else:
            Y = np.full((len(names), N + 1), np.nan)
        lg = LOG[:, b * N:(b + 1) * N]
        lg = np.column_stack([lg, lg[:, -1:]])
        d = {"t": Tg, "theta": Y[iy[0]], "dp": Y[iy[1]], "slip_margin": Y[iy[2]],
             "theta_ref": np.r_[ref[0], ref[0, -1]], "finite": bool(finite and np.all(np.isfinite(Y)))}
        for j, n in enumerate(LOG_NAMES):
            d[n] = lg[j]
        # inside the valid domain the states declare (e.g. reservoir.V > 0) over the whole run
        d["in_domain"] = bool(finite and not any(np.any(v.violated(X[i], lo, hi))
                                                 for i, v, lo, hi in state_bounds(model, p)))
        if slip_rows:  # the ball as a body: the farthest it slid along a pad [m] (the verdict's slide bound)
            d["slip_distance"] = float(np.max(X[slip_rows])) if finite else float("nan")
        out.append(d)
    return out
