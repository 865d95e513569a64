"""valgrind memcheck on the FMU's C code (instantiate, step, FMU state, serialize, bad calls, reset,
model exchange, free): no memory errors and no leaks. Builds the harness from the FMU's own
``sources/`` (which also shows that the shipped sources rebuild)."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

pytestmark = pytest.mark.slow


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
@pytest.mark.parametrize("which, input_name", [("plant2", "i_cmd"), ("ctrl2", "theta")])
def test_memcheck_clean(which, input_name, request, tmp_path):
    """Source: tool — valgrind memcheck finds no error in the FMU's C."""
    built = request.getfixturevalue(which)
    with zipfile.ZipFile(built.path) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    md = read_model_description(built.path)
    vr_in = {v.name: v.valueReference for v in md.modelVariables}[input_name]
    nx = len(md.derivatives)
    units = ["model.c", "hg_casadi.c", "hg_core.c", "hg_solver.c", "fmi2Functions.c"]
    harness = __file__.replace("test_valgrind.py", "valgrind_harness.c")
    exe = tmp_path / "harness"
    r = subprocess.run(["gcc", "-g", "-O1", "-std=c99", "-D_POSIX_C_SOURCE=200809L", f"-I{src}", "-o", str(exe),
                        harness, *[str(src / u) for u in units], "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=all",
                        "--show-leak-kinds=all", str(exe), md.guid, str(vr_in), str(nx),
                        "cs-only" if md.modelExchange is None else "both"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr
    assert "All heap blocks were freed" in r.stderr
