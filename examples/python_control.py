"""The plant in python-control: NonlinearIOSystem, exact linearisation, Bode plot, interconnect.

``hydrogrip.plant_iosys`` gives the plant as a ``control.NonlinearIOSystem`` (signal names without dots,
SI units in ``sys.units``, every model parameter in ``sys.params``). This example finds the steady state
holding the ball at 60° with ``find_eqpt``, linearises it exactly, plots the current → angle Bode diagram
for two leakage values, and closes a proportional angle loop with ``interconnect`` and
``input_output_response`` (``--small``: 0.05 s instead of 0.5 s).

    python examples/python_control.py --out out/examples/python_control
"""

import math
import os

import control
import numpy as np
from _common import parse, parser

from hydrogrip import plant_iosys
from hydrogrip.plotting import _mpl


def main():
    args = parse(parser("python_control", __doc__.splitlines()[0]))
    sys = plant_iosys(fidelity="standard", object="weight-contact")
    print(sys.input_labels, "units:", {k: sys.units[k] for k in sys.input_labels})
    th = math.radians(60.0)
    x_op, u_op = sys.model.operating_point(th)                       # native Newton steady state
    ir = sys.state_labels.index("reservoir_V")                       # the conserved oil fixes this state
    y0 = np.zeros(sys.noutputs)
    y0[sys.output_labels.index("theta")] = th
    xe, ue = control.find_eqpt(sys, x_op, u_op, y0=y0, ix=[ir], iu=[sys.input_labels.index("F_d")],
                               iy=[sys.output_labels.index("theta")], idx=[j for j in range(sys.nstates) if j != ir])
    print(f"holding current at 60°: find_eqpt {ue[0]:.6f} A, native {u_op[0]:.6f} A")
    plt = _mpl()
    fig = plt.figure(figsize=(8, 6))
    w = np.logspace(-1, 3.5, 400)
    for k_leak in (2.5e-13, 1e-12):
        lin = control.linearize(sys, xe, ue, params={"pump.K_leak": k_leak}, copy_names=True)
        G = lin[sys.output_labels.index("theta"), sys.input_labels.index("i_cmd")]
        control.bode_plot(G, w, label=f"K_leak = {k_leak:g} m3/(s.Pa)")
    fig.suptitle("θ / i_cmd at 60°, 2 kg (exact linearisation)")
    path = os.path.join(args.out, "bode.png")
    plt.savefig(path, dpi=100)
    plt.close("all")
    print(f"figure -> {path}")
    # a proportional angle loop around the holding current, with a 0.05 rad reference step
    k = 2.0
    ctrl = control.nlsys(None, lambda t, x, u, p: np.array([u[2] + k * (u[0] - u[1])]),
                         inputs=["theta_ref", "theta", "i_ff"], outputs=["i_cmd"], name="ctrl")
    loop = control.interconnect([sys, ctrl], inputs=["theta_ref", "i_ff", "F_d"], outputs=["theta", "dp"],
                                check_unused=False, name="loop")
    T = np.linspace(0, 0.05 if args.small else 0.5, 51)
    U = np.vstack([np.full(T.size, th + 0.05), np.full(T.size, ue[0]), np.zeros(T.size)])
    r = control.input_output_response(loop, T, U, xe, solve_ivp_method="LSODA",
                                      solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-12))
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax[0].plot(T, np.degrees(r.outputs[0]))
    ax[0].set_ylabel("θ [deg]")
    ax[1].plot(T, r.outputs[1] / 1e6)
    ax[1].set_ylabel("Δp [MPa]")
    ax[1].set_xlabel("time [s]")
    ax[0].set_title(f"P angle loop (k = {k} A/rad), θ_ref 60° → 62.9°")
    path = os.path.join(args.out, "p_loop.png")
    fig.savefig(path, dpi=100)
    print(f"figure -> {path}")


if __name__ == "__main__":
    main()
