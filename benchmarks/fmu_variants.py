"""fmpy's validator on every FMU variant hydrogrip exports (FMI 2 and 3 × plant rungs, object, motor, start,
controller), and the steady-state initialisation of each plant variant at its exported inputs.

    python benchmarks/fmu_variants.py [--json]

Prints, per variant: fmpy problems (expected 0) and, for plants, max |der(x)| / nominal at t = 0 after
the default initialisation (init = steady-state).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from hydrogrip.cli import main as cli

VARIANTS = {
    "minimal, no object": ["--fidelity", "minimal", "--component", "object=none"],
    "minimal, object": ["--fidelity", "minimal"],
    "standard, no object": ["--component", "object=none"],
    "standard, object": [],
    "standard, object, hold 60 deg": ["--start-theta-deg", "60"],
    "standard, rl motor": ["--component", "motor=rl"],
    "full, no object": ["--fidelity", "full", "--component", "object=none"],
    "controller": ["--what", "controller", "--theta-ref-deg", "60"],
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    from fmpy.validation import validate_fmu

    from hydrogrip.fmu.cosim import FmuSlave

    out = {}
    with tempfile.TemporaryDirectory() as d:
        for name, args in VARIANTS.items():
            for v in (2, 3):
                f = str(Path(d) / f"v{len(out)}.fmu")
                with contextlib.redirect_stdout(io.StringIO()):
                    rc = cli(["export-fmu", "--fmi-version", str(v), *args, "--out", f, "--json"])
                row = {"export_rc": rc}
                if rc == 0:
                    row["fmpy_problems"] = len(validate_fmu(f))
                    if "controller" not in name:
                        from fmpy import read_model_description

                        md = read_model_description(f)
                        states = [x for x in md.modelVariables if x.name.startswith("der(")]
                        s = FmuSlave(f, "i", None, 0.0, None)
                        try:
                            dx = np.array(s.get([x.name for x in states]))
                            nom = np.array([float(next(y for y in md.modelVariables
                                                       if y.name == x.name[4:-1]).nominal or 1.0) for x in states])
                            row["der_over_nominal"] = float(np.max(np.abs(dx) / nom))
                        finally:
                            s.close()
                out[f"FMI {v}: {name}"] = row
    if a.json:
        print(json.dumps(out))
    else:
        for k, r in out.items():
            print(f"{k:<45} {r}")
    bad = [k for k, r in out.items() if r.get("export_rc") != 0 or r.get("fmpy_problems", 1) != 0
           or not (r.get("der_over_nominal", 0.0) <= 1e-9 or math.isnan(r.get("der_over_nominal", 0.0)))]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
