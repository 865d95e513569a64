"""Shared bits of the example scripts: the output folder and the small-size switch.

Every example takes ``--out DIR`` (default ``out/examples/<name>``) and ``--small`` (tiny sizes, the
test suite's setting; also on when the environment variable ``HYDROGRIP_EXAMPLES_SMALL=1``).
Figures are written with matplotlib's Agg backend (no display needed).
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")


def parser(name: str, description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"examples/{name}.py", description=description)
    p.add_argument("--out", default=os.path.join("out", "examples", name), help="output folder")
    p.add_argument("--small", action="store_true", help="tiny sizes (what the test suite runs)")
    return p


def parse(p: argparse.ArgumentParser):
    args = p.parse_args()
    args.small = args.small or os.environ.get("HYDROGRIP_EXAMPLES_SMALL") == "1"
    os.makedirs(args.out, exist_ok=True)
    return args
