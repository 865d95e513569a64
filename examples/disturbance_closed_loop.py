"""Closed-loop disturbance rejection: hold the 2 kg ball at 60°, push it down, watch the controller recover.

The paper's 2-DOF angle controller (PI on θ + no-load feedforward f(θ_ref)) over the pressure loop, at
1 kHz, on the ``disturbance`` scene's plant (standard rung + entrained-air oil). The push magnitude is
swept (10, 20, 30 N; ``--small``: 20 N only, a shorter horizon) and the angle, differential pressure and
friction margin are plotted against time.

    python examples/disturbance_closed_loop.py --out out/examples/disturbance
"""

import os

from _common import parse, parser

from hydrogrip import scenes
from hydrogrip.plotting import _mpl


def main():
    args = parse(parser("disturbance_closed_loop", __doc__.splitlines()[0]))
    pushes = [20.0] if args.small else [10.0, 20.0, 30.0]
    t_end = 2.5 if args.small else 5.0
    plt = _mpl()
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for push in pushes:
        r = scenes.run("disturbance", push=push, t_end=t_end)   # SI arguments: push [N], t_end [s]
        t = r.result.t
        m = r.metrics
        lab = f"{push:g} N: dip {m['max_angle_deviation_deg']:.2f}°, recovery {m['recovery_time_s']:.2f} s"
        ax[0].plot(t, r.result.output("theta") * 57.29577951308232, label=lab)
        ax[1].plot(t, r.result.output("dp") / 1e6)
        ax[2].plot(t, r.result.output("slip_margin"))
        print(f"push {push:5.1f} N  dip {m['max_angle_deviation_deg']:.3f} deg  recovery {m['recovery_time_s']:.3f} s  "
              f"peak dp {m['peak_dp_mpa']:.3f} MPa  min friction margin {m['min_friction_margin_n']:.3f} N")
    ax[0].set_ylabel("θ [deg]")
    ax[1].set_ylabel("Δp [MPa]")
    ax[2].set_ylabel("friction margin [N]")
    ax[2].axhline(0.0, color="r", lw=0.8)
    ax[2].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].set_title("2 kg ball held at 60°, downward push from 1 s to 2 s")
    fig.tight_layout()
    path = os.path.join(args.out, "disturbance.png")
    fig.savefig(path, dpi=100)
    print(f"figure -> {path}")


if __name__ == "__main__":
    main()
