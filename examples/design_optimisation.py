"""Design optimisation: the paper's gripper redesigned for the largest payload, with IPOPT on the static model.

1. The default problem of ``hydrogrip optimize``: the maximum payload held over 40–70° at 2 MPa, the finger
   radius a, wall b and offset d varied, every constraint of docs/design.md (4 MPa limit, the motor's
   continuous current and its winding temperature from the plant's thermal component, the reservoir
   volume, the geometry, the friction condition for 2, 6 and 10 kg).
2. The optimum is checked: IPOPT's KKT report, and (``--small``: 1 restart, a 5 × 5 grid; otherwise 3 and
   9 × 9) restarts from random designs and dense closed-form grids on the two-variable slices.
3. Figures: the objective against each variable near the optimum, and the payload against the angle
   before and after (``design_sweeps.png``, ``design_payload.png`` in ``--out``).

    python examples/design_optimisation.py --out out/examples/design_optimisation
"""

from _common import parse, parser

from hydrogrip import design


def main():
    args = parse(parser("design_optimisation", __doc__.splitlines()[0]))
    prob = design.DesignProblem()
    res = design.optimize(prob, multistart=1 if args.small else 3, grid=5 if args.small else 9)
    d = res.as_dict()
    print(f"paper's design: {res.baseline_objective:.4g} kg; optimum: {res.optimum_objective:.4g} kg "
          f"({res.optimum_objective / res.baseline_objective:.2f}x), IPOPT {res.status} in {res.iterations} "
          f"iterations, constraint violation {res.constraint_violation:.2g}")
    print("optimum design:", ", ".join(f"{k} = {v}" for k, v in d["optimum"]["design"].items()))
    print("active constraints:", "; ".join(res.active))
    better = [m for m in res.multistart if m["better_than_optimum"]] + [g for g in res.grid if g["better_than_optimum"]]
    print(f"verification: {len(res.multistart)} restarts and {len(res.grid)} grid slices, "
          f"{len(better)} better than the optimum")
    for p in design.plots(res, args.out):
        print(f"figure -> {p}")


if __name__ == "__main__":
    main()
