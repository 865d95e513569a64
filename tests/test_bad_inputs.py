"""The catalogue of bad inputs (issue 14), as one table over the command line and the Python API.

Every case is what a new user could type. Each asserts, against the rule the README states (not against
the program's own output):

* the exit code (2 for bad input, argparse's convention) or the exception type (:class:`InputError`);
* one line on stderr, starting ``hydrogrip COMMAND: error:``, with no traceback, and nothing on stdout;
* a message naming the quantity (or the flag / field / file) and, where the input is a number, its
  valid range with the unit (the needles of the table);
* no file left behind: the working folder holds, after the case, exactly what it held before (no output,
  no hidden ``.tmp-*`` temporary).

The CLI cases call :func:`hydrogrip.cli.main` in-process (fast: every case fails before any simulation);
a few subprocess cases at the end check real exit codes, tracebacks and signals (SIGTERM, Ctrl-C).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile

import pytest

from hydrogrip.cli import main
from hydrogrip.dynamics.errors import InputError

# ---------------------------------------------------------------------------------------------
# fixtures of the working folder: files and folders some cases point at
# ---------------------------------------------------------------------------------------------
FAKE_MD = """<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="fake" guid="x">
  <VendorAnnotations><Tool name="hydrogrip"><hydrogrip meta='{"fidelity": {}, "what": "plant"}'/></Tool>
  </VendorAnnotations>
</fmiModelDescription>
"""


def _setup_folder(root):
    """A working folder with the things bad paths point at."""
    (root / "afile").write_text("not a folder\n")
    (root / "old.csv").write_text("t [s]\n0\n")
    (root / "old.png").write_bytes(b"\x89PNG old")
    (root / "old.fmu").write_bytes(b"old")
    (root / "adir.csv").mkdir()
    (root / "adir.fmu").mkdir()
    (root / "figs").mkdir()
    (root / "figs" / "free_bending.png").write_bytes(b"old")
    (root / "plots").mkdir()
    (root / "plots" / "bode.png").write_bytes(b"old")
    (root / "sw").mkdir()
    (root / "sw" / "sweep.csv").write_text("old\n")
    (root / "dm").mkdir()
    (root / "dm" / "disturbance.png").write_bytes(b"old")
    (root / "notzip.fmu").write_text("plain text\n")
    with zipfile.ZipFile(root / "fake.fmu", "w") as z:
        z.writestr("modelDescription.xml", FAKE_MD)
    (root / "griper.toml").write_text('[griper]\na = "5 mm"\n')
    (root / "radius.toml").write_text('[gripper]\nradius = "5 mm"\n')
    (root / "toplevel.toml").write_text('K_leak = 2e-13\n')
    (root / "pumpkey.toml").write_text('[pump]\nK_lek = 2e-13\n')
    (root / "baseset.toml").write_text('set = "paperz"\n')
    (root / "unit.toml").write_text('a = "5 MPa"\n')
    (root / "range.toml").write_text('[gripper]\nb = "90 mm"\n')
    (root / "broken.toml").write_text('a = = 5\n')
    (root / "motor.json").write_text('{"motr": {"i_max": 3}}')
    # issue 31: input files as other tools write them, and folders that commands own
    (root / "list.json").write_text('[{"pump": {"K_leak": 2e-13}}]')
    (root / "number.json").write_text('42')
    (root / "adir.toml").mkdir()
    (root / "latin1.toml").write_bytes('[gripper]\n# caf\xe9\na = "5 mm"\n'.encode("latin-1"))
    (root / "bomrange.toml").write_bytes(b"\xef\xbb\xbf[gripper]\r\nb = \"90 mm\"\r\n")
    (root / "crlf.toml").write_bytes(b"[gripper]\r\nradius = \"5 mm\"\r\n")
    (root / "semi_dec.csv").write_text("t [s];theta [deg]\n0;1,5\n0,1;2,5\n0,2;3,5\n")
    (root / "ragged.csv").write_text("t [s],theta [deg]\n0,1\n0.1;2\n0.2,3\n")
    (root / "calplots").mkdir()
    (root / "calplots" / "calibration_fit.png").write_bytes(b"old")
    (root / "optplots").mkdir()
    (root / "optplots" / "design_payload.png").write_bytes(b"old")
    (root / "dmfake").mkdir()
    (root / "dmfake" / "disturbance.png").write_bytes(b"someone else's")
    (root / "dmfake" / ".hydrogrip-demo.json").write_text('{"written_by": "someone else", "files": ["disturbance.png"]}')


def _listing(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    _setup_folder(tmp_path)
    monkeypatch.chdir(tmp_path)
    # the catalogue is about the error line: progress lines of a command that worked > 2 s before it failed
    # (export-fmu assembling its model on a loaded machine) are not part of it
    monkeypatch.setenv("HYDROGRIP_PROGRESS", "0")
    before = _listing(tmp_path)
    yield tmp_path
    assert _listing(tmp_path) == before, "a file was left behind"


# ---------------------------------------------------------------------------------------------
# The catalogue: (command line, needles) — every case exits 2
# ---------------------------------------------------------------------------------------------
ST = ["static", "--angle-deg", "40", "--pressure-mpa", "2"]
SIM = ["simulate", "free-bending", "--quiet"]
PH = ["simulate", "payload-hold", "--quiet"]
DI = ["simulate", "disturbance", "--quiet"]
SW = ["sweep", "--kp", "1e5:1e6:2", "--ki", "1e5", "--out", "swnew"]
EX = ["export-fmu", "--out", "new.fmu"]
EXC = ["export-fmu", "--what", "controller", "--out", "new.fmu"]
CK = ["check-fmu", "fake.fmu"]
MC = ["montecarlo", "--vary", "pump.K_leak=lognormal:nom:0.5", "--out", "mcnew"]
RANGE_T = "(0, 1e+10] s"

CLI = [
    # --- static: the operating point
    (["static", "--angle-deg", "-5", "--pressure-mpa", "2"], ["--angle-deg", "bend angle", "(0, 180] deg"]),
    (["static", "--angle-deg", "0", "--pressure-mpa", "2"], ["--angle-deg", "(0, 180] deg"]),
    (["static", "--angle-deg", "181", "--pressure-mpa", "2"], ["--angle-deg", "(0, 180] deg"]),
    (["static", "--angle-deg", "nan", "--pressure-mpa", "2"], ["--angle-deg", "not a finite number", "(0, 180] deg"]),
    (["static", "--angle-deg", "inf", "--pressure-mpa", "2"], ["--angle-deg", "(0, 180] deg"]),
    (["static", "--angle-deg", "forty", "--pressure-mpa", "2"], ["--angle-deg", "invalid float value", "deg"]),
    (["static", "--pressure-mpa", "2"], ["--angle-deg"]),
    (["static", "--angle-deg", "40"], ["--pressure-mpa"]),
    (["static", "--angle-deg", "40", "--pressure-mpa", "-1"], ["--pressure-mpa", "pressure", "[0, 20] MPa"]),
    (["static", "--angle-deg", "40", "--pressure-mpa", "25"], ["--pressure-mpa", "[0, 20] MPa"]),
    (["static", "--angle-deg", "40", "--pressure-mpa", "inf"], ["--pressure-mpa", "[0, 20] MPa"]),
    (["static", "--angle-deg", "40", "--pressure-mpa", "nan"], ["--pressure-mpa", "[0, 20] MPa"]),
    (["static", "--angle-deg", "40", "--pressure-mpa", "2MPa"], ["--pressure-mpa", "invalid float value"]),
    (ST + ["--mass-kg", "-3"], ["--mass-kg", "object mass", "[0, 1000] kg"]),
    (ST + ["--mass-kg", "1001"], ["--mass-kg", "[0, 1000] kg"]),
    (ST + ["--mass-kg", "nan"], ["--mass-kg", "[0, 1000] kg"]),
    (ST + ["--mass-kg", "heavy"], ["--mass-kg", "invalid float value"]),
    (ST + ["--w", "0.3,0.3,0.3,0.3,0.3"], ["w [1]", "must sum to 1"]),
    (ST + ["--w", "0.5,0.5"], ["2 values given", "n_s = 5"]),
    (ST + ["--w", "femm"], ["unknown name 'femm'"]),
    (ST + ["--w", "-0.2,0,0.1,0.3,0.9"], ["must sum to 1", "1.1"]),       # documented form, a wrong sum
    (ST + ["--w", "-0.2,0,0.1,0.3"], ["4 values given"]),
    (ST + ["--params", "papr"], ["unknown parameter set 'papr'", "paper, table1", "did you mean 'paper'"]),
    (ST + ["--params", "missing.toml"], ["missing.toml", "does not exist"]),
    (ST + ["--params", "griper.toml"], ["unknown table [griper]", "did you mean 'gripper'"]),
    (ST + ["--params", "radius.toml"], ["no parameter 'radius'", "known:"]),
    (ST + ["--params", "toplevel.toml"], ["no parameter 'K_leak'", "[pump]"]),
    (ST + ["--params", "pumpkey.toml"], ["[pump]", "no parameter 'K_lek'", "did you mean 'K_leak'"]),
    (ST + ["--params", "baseset.toml"], ["unknown base set 'paperz'", "paper, table1"]),
    (ST + ["--params", "unit.toml"], ["GripperParams.a", "MPa", "[0.0005, 0.05] m"]),
    (ST + ["--params", "range.toml"], ["GripperParams.b = 0.09 m", "[0.0002, 0.05] m"]),
    (ST + ["--params", "broken.toml"], ["broken.toml", "cannot be parsed"]),
    (ST + ["--params", "motor.json"], ["unknown table [motr]", "did you mean 'motor'"]),
    # --- figures: the output folder and the parameter set
    (["figures", "--out", "afile"], ["--out", "is a file, not a folder"]),
    (["figures", "--out", "nowhere/figs"], ["--out", "parent folder", "does not exist"]),
    (["figures", "--out", "afile/figs"], ["--out", "is a file, not a folder"]),
    (["figures", "--out", "figs"], ["--out", "free_bending.png", "exists", "--force"]),
    (["figures", "--out", "newfigs", "--params", "nope"], ["unknown parameter set 'nope'"]),
    (["figures", "--out", "newfigs", "--w", "femm"], ["unknown name 'femm'"]),
    (["figures", "--out", "newfigs", "--params", "griper.toml"], ["unknown table [griper]"]),
    # --- simulate: horizon, grid, solver numbers
    (SIM + ["--t-end-s", "-1"], ["--t-end-s", "simulation horizon", RANGE_T]),
    (SIM + ["--t-end-s", "0"], ["--t-end-s", RANGE_T]),
    (SIM + ["--t-end-s", "nan"], ["--t-end-s", "not a finite number", RANGE_T]),
    (SIM + ["--t-end-s", "inf"], ["--t-end-s", RANGE_T]),
    (SIM + ["--t-end-s", "1e11"], ["--t-end-s", RANGE_T]),
    (SIM + ["--t-end-s", "ten"], ["--t-end-s", "invalid float value", " s"]),
    (SIM + ["--t-end-s", "1e9", "--dt-out-s", "0.01"],
     ["scene 'free-bending'", "samples", "GB", "memory limit of 4 GB", "--max-memory-gb"]),
    (SIM + ["--t-end-s", "1e5", "--dt-out-s", "1e-6"], ["samples", "memory limit", "--dt-out-s"]),
    (SIM + ["--t-end-s", "100", "--max-memory-gb", "0.001"], ["memory limit of 0.001 GB"]),
    (SIM + ["--max-memory-gb", "0"], ["--max-memory-gb", "memory limit", "[0.001, 1e+06]"]),
    (SIM + ["--max-memory-gb", "-4"], ["--max-memory-gb", "[0.001, 1e+06]"]),
    (SIM + ["--rtol", "0"], ["--rtol", "relative tolerance", "[1e-14, 0.5]"]),
    (SIM + ["--rtol", "1"], ["--rtol", "[1e-14, 0.5]"]),
    (SIM + ["--rtol", "-1e-6"], ["--rtol", "[1e-14, 0.5]"]),
    (SIM + ["--rtol", "abc"], ["--rtol", "invalid float value"]),
    (SIM + ["--atol", "0"], ["--atol", "absolute tolerance", "[1e-16, 1]"]),
    (SIM + ["--atol", "2"], ["--atol", "[1e-16, 1]"]),
    (SIM + ["--dt-out-s", "0"], ["--dt-out-s", "output grid step", "[1e-07, 10000] s"]),
    (SIM + ["--dt-out-s", "-0.01"], ["--dt-out-s", "[1e-07, 10000] s"]),
    (SIM + ["--dt-out-s", "1e5"], ["--dt-out-s", "[1e-07, 10000] s"]),
    (SIM + ["--max-step-s", "0"], ["--max-step-s", "largest internal step", "(0, 10000] s"]),
    (SIM + ["--max-step-s", "-1"], ["--max-step-s", "(0, 10000] s"]),
    (SIM + ["--fixed-step-s", "0"], ["--fixed-step-s", "[1e-09, 10] s"]),
    (SIM + ["--fixed-step-s", "100"], ["--fixed-step-s", "[1e-09, 10] s"]),
    (DI + ["--substeps", "0"], ["--substeps", "RK4 steps", "[1, 10000]"]),
    (DI + ["--substeps", "1.5"], ["--substeps", "whole number", "[1, 10000]"]),
    (DI + ["--substeps", "20000"], ["--substeps", "[1, 10000]"]),
    (SIM + ["--engine", "stepper"], ["--engine applies to the closed-loop scenes"]),
    (SIM + ["--substeps", "4"], ["--substeps applies to the closed-loop scenes"]),
    (DI + ["--rtol", "1e-9"], ["--rtol would be ignored"]),
    (SIM + ["--solver", "euler"], ["--solver", "invalid choice"]),
    (SIM + ["--fidelity", "huge"], ["--fidelity", "invalid choice"]),
    # --- simulate: scene arguments (display units, ranges from the scene-argument declarations)
    (SIM + ["--current-a", "-1"], ["--current-a", "motor current", "[0, 100] A"]),
    (SIM + ["--current-a", "200"], ["--current-a", "[0, 100] A"]),
    (SIM + ["--current-a", "nan"], ["--current-a", "not a finite number", "[0, 100] A"]),
    (SIM + ["--current-a", "50"], ["current", "motor.i_max"]),                 # above the drive's limit
    (SIM + ["--t-step-s", "-1"], ["--t-step-s", "[0, 10000] s"]),
    (["simulate", "pressure-step", "--quiet", "--dp-mpa", "0"], ["--dp-mpa", "(0, 20] MPa"]),
    (["simulate", "pressure-step", "--quiet", "--dp-mpa", "30"], ["--dp-mpa", "(0, 20] MPa"]),
    (PH + ["--theta-hold-deg", "200"], ["--theta-hold-deg", "(0, 180] deg"]),
    (PH + ["--theta-hold-deg", "0"], ["--theta-hold-deg", "(0, 180] deg"]),
    (PH + ["--component", "object=weight-contact", "--theta-hold-deg", "30"], ["short of the contact angle"]),
    (PH + ["--mass-kg", "-1"], ["--mass-kg", "[0, 1000] kg"]),
    (PH + ["--contact-angle-deg", "0"], ["--contact-angle-deg", "(0, 180] deg"]),
    (PH + ["--contact-angle-deg", "-10"], ["--contact-angle-deg", "(0, 180] deg"]),
    (DI + ["--kp", "-1"], ["--kp", "proportional gain", "[0, 1e+10] Pa/rad"]),
    (DI + ["--kp", "1e11"], ["--kp", "[0, 1e+10] Pa/rad"]),
    (DI + ["--ki", "-1"], ["--ki", "integral gain", "[0, 1e+12] Pa/(rad.s)"]),
    (DI + ["--ki", "1e13"], ["--ki", "[0, 1e+12] Pa/(rad.s)"]),
    (DI + ["--theta-ref-deg", "0"], ["--theta-ref-deg", "(0, 180] deg"]),
    (DI + ["--theta-ref-deg", "200"], ["--theta-ref-deg", "(0, 180] deg"]),
    (DI + ["--push-n", "1e6"], ["--push-n", "disturbance force", "[-100000, 100000] N"]),
    (DI + ["--push-start-s", "-1"], ["--push-start-s", "[0, 10000] s"]),
    (DI + ["--push-duration-s", "-1"], ["--push-duration-s", "[0, 10000] s"]),
    (DI + ["--rate-hz", "0"], ["--rate-hz", "sample rate", "[1, 1e+06] Hz"]),
    (DI + ["--rate-hz", "1e7"], ["--rate-hz", "[1, 1e+06] Hz"]),
    (DI + ["--pressure-kp", "-1"], ["--pressure-kp", "A/Pa"]),
    (["simulate", "step", "--quiet", "--t-end-s", "0.3"], ["--t-step-s 0.5 s", "--t-end-s 0.3 s"]),   # step after the end
    (DI + ["--p-limit-mpa", "0"], ["--p-limit-mpa", "MPa"]),
    (SIM + ["--theta-hold-deg", "50"], ["--theta-hold-deg does not apply to scene 'free-bending'"]),
    (SIM + ["--arg", "t_step=abc"], ["--arg t_step=abc", "not a number"]),
    (SIM + ["--arg", "nonsense=1"], ["has no argument", "nonsense"]),
    (SIM + ["--arg", "t_step"], ["--arg", "NAME=VALUE"]),
    (SIM + ["--arg", "current=-1"], ["current", "[0, 100] A"]),
    # --- simulate: parameters
    (SIM + ["--params", "papr"], ["unknown parameter set 'papr'", "paper, table1"]),
    (SIM + ["--params", "griper.toml"], ["unknown table [griper]", "did you mean 'gripper'"]),
    (SIM + ["--params", "pumpkey.toml"], ["no parameter 'K_lek'", "did you mean 'K_leak'"]),
    (SIM + ["--set", "pump.K_lek=1e-13"], ["no parameter 'K_lek'", "did you mean 'K_leak'"]),
    (SIM + ["--set", "nogroup.K=1"], ["unknown group 'nogroup'"]),
    (SIM + ["--set", "gripper.a=5kg"], ["unit 'kg'", "m"]),
    (SIM + ["--set", "gripper.a=5zorkmid"], ["unknown unit 'zorkmid'"]),
    (SIM + ["--set", "gripper.a=5parsec"], ["GripperParams.a", "outside its valid range [0.0005, 0.05] m"]),  # pint knows parsecs
    (SIM + ["--set", "gripper.a=-5mm"], ["GripperParams.a", "[0.0005, 0.05] m"]),
    (SIM + ["--set", "pump.K_leak=-1e-13"], ["PumpParams.K_leak", "[0, 1e-09] m3/(s.Pa)"]),
    (SIM + ["--set", "K_leak=1e-13"], ["GROUP.NAME"]),
    (SIM + ["--set", "pump.K_leak"], ["--set", "GROUP.NAME=VALUE"]),
    (SIM + ["--component", "oil=mud"], ["unknown level 'mud'"]),
    (SIM + ["--component", "hose=long"], ["hose"]),
    (SIM + ["--w", "femm"], ["unknown name 'femm'"]),
    (SIM + ["--w", "-0.2,0,0.1,0.3,0.9"], ["must sum to 1"]),
    (["simulate", "nope", "--quiet"], ["unknown scene 'nope'", "free-bending"]),
    (["simulate", "--quiet"], ["give a SCENE"]),
    # --- simulate: output paths (all checked before any work)
    (SIM + ["--out", "x.txt"], ["--out", "must end in .csv"]),
    (SIM + ["--out", "missing/x.csv"], ["--out", "folder", "missing", "does not exist"]),
    (SIM + ["--out", "afile/x.csv"], ["--out", "is a file, not a folder"]),
    (SIM + ["--out", "old.csv"], ["--out old.csv", "exists", "--force"]),
    (SIM + ["--out", "adir.csv"], ["--out adir.csv", "is a folder"]),
    (SIM + ["--out", ""], ["--out", "give a file name"]),
    (SIM + ["--plot", "x.jpg"], ["--plot", "must end in .png or .pdf or .svg"]),
    (SIM + ["--plot", "missing/x.png"], ["--plot", "does not exist"]),
    (SIM + ["--plot", "old.png"], ["--plot old.png", "exists", "--force"]),
    (SIM + ["--out", "new.csv", "--plot", "afile/x.png"], ["--plot", "is a file, not a folder"]),
    # --- tune
    (["tune", "--angle-deg", "0"], ["--angle-deg", "design bend angle", "[1, 179] deg"]),
    (["tune", "--angle-deg", "180"], ["--angle-deg", "[1, 179] deg"]),
    (["tune", "--angle-deg", "nan"], ["--angle-deg", "not a finite number"]),
    (["tune", "--mass-kg", "-3"], ["--mass-kg", "object mass", "[0, 1000] kg"]),
    (["tune", "--rate-hz", "0"], ["--rate-hz", "[1, 1e+06] Hz"]),
    (["tune", "--rate-hz", "1e7"], ["--rate-hz", "[1, 1e+06] Hz"]),
    (["tune", "--pm-deg", "0"], ["--pm-deg", "phase-margin", "(0, 90) deg"]),
    (["tune", "--pm-deg", "120"], ["--pm-deg", "(0, 90) deg"]),
    (["tune", "--gm-db", "0"], ["--gm-db", "gain-margin", "(0, 60)"]),
    (["tune", "--gm-db", "-3"], ["--gm-db", "(0, 60)"]),
    (["tune", "--robust", "huge"], ["--robust", "invalid choice"]),
    (["tune", "--plot-dir", "afile"], ["--plot-dir", "is a file, not a folder"]),
    (["tune", "--plot-dir", "afile/x"], ["--plot-dir", "is a file, not a folder"]),
    (["tune", "--plot-dir", "missing/x"], ["--plot-dir", "does not exist"]),
    (["tune", "--plot-dir", "plots"], ["--plot-dir", "bode.png", "exists", "--force"]),
    (["tune", "--set", "pump.K_lek=1"], ["no parameter 'K_lek'"]),
    # --- sweep
    (["sweep", "--kp=-1:1e6:2", "--ki", "1", "--out", "swnew"], ["--kp", "K_P", "[0, 1e+10] Pa/rad"]),
    (["sweep", "--kp", "-1:1e6:2", "--ki", "1", "--out", "swnew"], ["--kp", "[0, 1e+10] Pa/rad"]),
    (["sweep", "--kp", "1:1e11:3", "--ki", "1", "--out", "swnew"], ["--kp", "[0, 1e+10] Pa/rad"]),
    (["sweep", "--kp", "1:2:0", "--ki", "1", "--out", "swnew"], ["--kp", "grid count", "[1, 10000]"]),
    (["sweep", "--kp", "1:2:1e6", "--ki", "1", "--out", "swnew"], ["--kp", "grid count", "[1, 10000]"]),
    (["sweep", "--kp", "1:2:2.5", "--ki", "1", "--out", "swnew"], ["--kp", "whole number"]),
    (["sweep", "--kp", "1:2", "--ki", "1", "--out", "swnew"], ["--kp", "A:B:N"]),
    (["sweep", "--kp", "abc", "--ki", "1", "--out", "swnew"], ["--kp", "invalid float value"]),
    (["sweep", "--kp", "1", "--ki", "-1", "--out", "swnew"], ["--ki", "[0, 1e+12] Pa/(rad.s)"]),
    (["sweep", "--kp", "1", "--ki", "1:2:100000", "--out", "swnew"], ["--ki", "[1, 10000]"]),
    (["sweep", "--kp", "1:1e6:10000", "--ki", "1:1e6:10000", "--out", "swnew"],
     ["1e+08 gain pairs", "1e+06", "coarser"]),
    (SW + ["--t-end-s", "-1"], ["--t-end-s", RANGE_T]),
    (SW + ["--t-end-s", "0"], ["--t-end-s", RANGE_T]),
    (SW + ["--t-end-s", "0.5"], ["--t-end-s = 0.5 s", "before", "push", "--t-end-s > 1 s"]),
    (SW + ["--workers", "0"], ["--workers", "[1, 1024]"]),
    (SW + ["--workers", "1.5"], ["--workers", "whole number"]),
    (SW + ["--chunk", "0"], ["--chunk", "[1, 1e+09]"]),
    (SW + ["--push-n", "1e6"], ["--push-n", "[-100000, 100000] N"]),
    (SW + ["--theta-ref-deg", "0"], ["--theta-ref-deg", "(0, 180] deg"]),
    (SW + ["--scene", "free-bending"], ["cannot be swept"]),
    (["sweep", "--kp", "1", "--ki", "1", "--out", "afile"], ["--out", "is a file, not a folder"]),
    (["sweep", "--kp", "1", "--ki", "1", "--out", "missing/sw"], ["--out", "does not exist"]),
    (["sweep", "--kp", "1", "--ki", "1", "--out", "sw"], ["--out", "sweep.csv", "exists", "--force"]),
    (SW + ["--max-memory-gb", "0"], ["--max-memory-gb", "[0.001, 1e+06]"]),
    # --- demo
    (["demo", "--out", "afile"], ["--out", "is a file, not a folder"]),
    (["demo", "--out", "missing/dm"], ["--out", "does not exist"]),
    (["demo", "--out", "dm"], ["--out", "disturbance.png", "exists", "--force"]),
    (["demo", "--out", "dmnew", "--push-n", "1e6"], ["--push-n", "[-100000, 100000] N"]),
    (["demo", "--out", "dmnew", "--push-n", "strong"], ["--push-n", "invalid float value"]),
    (["demo", "--out", "dmnew", "--robust", "x"], ["--robust", "invalid choice"]),
    # --- export-fmu
    (["export-fmu", "--out", "x.zip"], ["--out", "must end in .fmu"]),
    (["export-fmu", "--out", "missing/x.fmu"], ["--out", "does not exist"]),
    (["export-fmu", "--out", "afile/x.fmu"], ["--out", "is a file, not a folder"]),
    (["export-fmu", "--out", "old.fmu"], ["--out old.fmu", "exists", "--force"]),
    (["export-fmu", "--out", "adir.fmu"], ["--out adir.fmu", "is a folder"]),
    (EX + ["--start-theta-deg", "500"], ["--start-theta-deg", "bend angle", "[0, 180] deg"]),
    (EX + ["--start-theta-deg", "-1"], ["--start-theta-deg", "[0, 180] deg"]),
    (EX + ["--start-theta-deg", "nan"], ["--start-theta-deg", "not a finite number"]),
    (EX + ["--stop-time-s", "-1"], ["--stop-time-s", "stop time", "(0, 1e+06] s"]),
    (EX + ["--stop-time-s", "0"], ["--stop-time-s", "(0, 1e+06] s"]),
    (EX + ["--kp", "1e6"], ["--kp", "applies to --what controller"]),
    (EX + ["--fmi-version", "4"], ["--fmi-version", "invalid choice"]),
    (EX + ["--component", "oil=mud"], ["unknown level 'mud'"]),
    (EX + ["--params", "papr"], ["unknown parameter set 'papr'"]),
    (EX + ["--params", "griper.toml"], ["unknown table [griper]"]),
    (EXC + ["--kp", "-1"], ["--kp", "[0, 1e+10] Pa/rad"]),
    (EXC + ["--kp", "1e11"], ["--kp", "[0, 1e+10] Pa/rad"]),
    (EXC + ["--ki", "-5"], ["--ki", "[0, 1e+12] Pa/(rad.s)"]),
    (EXC + ["--pressure-kp", "-1"], ["--pressure-kp", "A/Pa"]),
    (EXC + ["--pressure-ki", "-1"], ["--pressure-ki", "A/(Pa.s)"]),
    (EXC + ["--rate-hz", "0"], ["--rate-hz", "[1, 1e+06] Hz"]),
    (EXC + ["--p-limit-mpa", "0"], ["--p-limit-mpa", "MPa"]),
    (EXC + ["--theta-ref-deg", "0"], ["--theta-ref-deg", "(0, 180] deg"]),
    # --- check-fmu
    (["check-fmu", "missing.fmu"], ["missing.fmu", "no such file"]),
    (["check-fmu", "notzip.fmu"], ["notzip.fmu", "is not an FMU"]),
    (["check-fmu", "adir.fmu"], ["adir.fmu", "is a folder, not a file"]),
    (CK + ["--t-end-s", "-1"], ["--t-end-s", RANGE_T]),
    (CK + ["--t-end-s", "0"], ["--t-end-s", RANGE_T]),
    (CK + ["--t-end-s", "1e7"], ["check-fmu", "samples", "memory limit of 4 GB", "--max-memory-gb"]),
    (CK + ["--step-s", "0"], ["--step-s", "communication step", "[1e-07, 10] s"]),
    (CK + ["--step-s", "-1e-3"], ["--step-s", "[1e-07, 10] s"]),
    (CK + ["--step-s", "5"], ["--step-s = 5 s", "longer than the horizon"]),
    (CK + ["--me-rtol", "0"], ["--me-rtol", "CVode", "[1e-14, 0.5]"]),
    (CK + ["--cs-rtol", "0"], ["--cs-rtol", "[1e-14, 0.5]"]),
    (CK + ["--tolerance", "-1"], ["--tolerance", "relative difference", "[0, 1000]"]),
    (CK + ["--tolerance", "nan"], ["--tolerance", "not a finite number"]),
    # --- the top level
    (["nosuchcommand"], ["invalid choice"]),
] + [
    # ===== issue 31: every request takes effect or is refused (the model the user asked for, not another one)
    (PH + ["--component", "object=none"], ["--component object=none", "object=body", "needs an object"]),
    (SIM + ["--component", "object=body"], ["--component object=body", "has no object"]),
    (["simulate", "long-hold", "--quiet", "--component", "thermal=off"], ["--component thermal=off", "thermal=two-node"]),
    (PH + ["--contact-angle-deg", "40"], ["--contact-angle-deg", "object.theta_c", "object=weight-contact"]),
    (SIM + ["--set", "reservoir.p_tank=1MPa"], ["--set reservoir.p_tank=1MPa", "membrane", "reservoir=tank"]),
    (SIM + ["--set", "ball.k_n=1e4"], ["--set ball.k_n=1e4", "object=body"]),
    (SIM + ["--fidelity", "minimal", "--set", "motor.L=1e-3"], ["--set motor.L=1e-3", "motor=current-loop"]),
    (SIM + ["--component", "pump=ideal", "--set", "pump.K_leak=1e-13"], ["pump.K_leak", "pump=leakage"]),
    (PH + ["--set", "object.k_c=1e5"], ["object.k_c", "object=weight-contact"]),
    (SIM + ["--set", "sensor.tau_theta=0.01"], ["sensor.tau_theta", "sensors=lag"]),
    (SIM + ["--component", "relief=none", "--set", "relief.p_crack=3MPa"], ["relief.p_crack", "relief=valve"]),
    (SIM + ["--set", "thermal.tau_w=10"], ["thermal.tau_w", "thermal=two-node"]),
    (PH + ["--set", "oil.alpha0=0.01"], ["oil.alpha0", "oil=air"]),
    (SIM + ["--set", "oil.beta=1e9"], ["oil.beta", "oil=constant-bulk"]),
    (SIM + ["--fidelity", "minimal", "--set", "finger.J_theta=1e-3"], ["finger.J_theta", "fingers=lumped"]),
    (DI + ["--dt-out-s", "0.01"], ["--dt-out-s would be ignored", "one row per controller sample"]),
    (DI + ["--max-step-s", "0.01"], ["--max-step-s would be ignored"]),
    (["simulate", "step", "--quiet", "--theta-start-deg", "65"],
     ["--theta-start-deg equals --theta-ref-deg", "zero size"]),
    # ===== the old spellings still refuse a bad value in one line, naming the flag typed
    (SIM + ["--t-end", "-1"], ["--t-end", RANGE_T]),
    (SIM + ["--dt-out", "0"], ["--dt-out", "[1e-07, 10000] s"]),
    (SW + ["--t-end", "0"], ["--t-end", RANGE_T]),
    (CK + ["--cs-step", "0"], ["--cs-step", "[1e-07, 10] s"]),
    (EX + ["--stop-time", "-1"], ["--stop-time", "(0, 1e+06] s"]),
    # ===== input files: wrong shape, folders, encodings (BOM / CRLF accepted: the error is the file's own one)
    (ST + ["--params", "list.json"], ["list.json", "holds a list", "not a table"]),
    (ST + ["--params", "number.json"], ["number.json", "holds a number", "not a table"]),
    (SIM + ["--params", "list.json"], ["list.json", "holds a list"]),
    (ST + ["--params", "adir.toml"], ["adir.toml", "is a folder, not a file"]),
    (ST + ["--params", "latin1.toml"], ["latin1.toml", "not UTF-8", "0xe9"]),
    (ST + ["--params", "bomrange.toml"], ["GripperParams.b = 0.09 m", "[0.0002, 0.05] m", "!\ufeff"]),
    (ST + ["--params", "crlf.toml"], ["no parameter 'radius'", "!\r"]),
    (["calibrate", "--data", "semi_dec.csv", "--estimate", "pump.K_leak"], ["semi_dec.csv", "semicolon",
                                                                            "decimal commas"]),
    (["calibrate", "--data", "adir.csv", "--estimate", "pump.K_leak"], ["--data adir.csv", "is a folder"]),
    (["calibrate", "--data", "missing.csv", "--estimate", "pump.K_leak"], ["--data missing.csv", "no such file"]),
    (["calibrate", "--data", "ragged.csv", "--estimate", "pump.K_leak"], ["row 3", "separator: comma", "semicolon"]),
    (["calibrate", "--data", "x.csv", "--estimate", "pump.K_leak", "--h-max-s", "0"],
     ["--h-max-s", "shooting interval", "[0.0001, 10] s"]),
    # ===== writers without --force refuse to replace their figures
    (["calibrate", "--data", "x.csv", "--estimate", "pump.K_leak", "--plot-dir", "calplots"],
     ["--plot-dir", "calibration_fit.png", "exists", "--force"]),
    (["optimize", "--plot-dir", "optplots"], ["--plot-dir", "design_payload.png", "exists", "--force"]),
    (["optimize", "--pressure-mpa", "0"], ["--pressure-mpa", "(0, 20] MPa"]),
    (["optimize", "--p-max-mpa", "30"], ["--p-max-mpa", "(0, 20] MPa"]),
    (["optimize", "--pressure-mpa", "5", "--p-max-mpa", "4"], ["--pressure-mpa = 5 MPa", "--p-max-mpa = 4 MPa"]),
    (["demo", "--out", "dmfake"], ["--out", "disturbance.png", "exists", "--force"]),   # a marker not the demo's
    # ===== montecarlo: every number checked while parsing, with its unit and range
    (MC + ["--runs", "0"], ["--runs", "[1, 1e+06]"]),
    (MC + ["--runs", "2.5"], ["--runs", "whole number"]),
    (MC + ["--seed", "-1"], ["--seed", "random seed"]),
    (MC + ["--confidence", "1"], ["--confidence", "(0, 1)"]),
    (MC + ["--kp", "-1"], ["--kp", "[0, 1e+10] Pa/rad"]),
    (MC + ["--ki", "nan"], ["--ki", "not a finite number"]),
    (MC + ["--push-n", "1.5e5"], ["--push-n", "[-100000, 100000] N"]),
    (MC + ["--theta-ref-deg", "0"], ["--theta-ref-deg", "(0, 180] deg"]),
    (MC + ["--t-end-s", "4000"], ["--t-end-s", "(0, 3600] s"]),
    (MC + ["--workers", "0"], ["--workers", "[1, 1024]"]),
    (MC + ["--chunk", "0"], ["--chunk", "[1, 1e+09]"]),
    # ===== export-fmu: the flag named is the one typed (not θ_ref), and the advice names a flag it has
    (EX + ["--start-theta-deg", "170"], ["--start-theta-deg = 170 deg", "joint stop", "!θ_ref"]),
    (EXC + ["--start-theta-deg", "0"], ["--start-theta-deg = 0 deg", "!θ_ref"]),
    (EXC + ["--p-limit-mpa", "5"], ["4.0 MPa", "--allow-above-fem 1", "!allow_above_fem=True"]),
    (EX + ["--allow-above-fem", "1"], ["--allow-above-fem", "applies to --what controller"]),
    (EX + ["--set", "thermal.tau_w=5"], ["--set thermal.tau_w=5", "thermal=two-node", "--component"]),
    (["tune", "--set", "reservoir.p_tank=1MPa"], ["--set reservoir.p_tank=1MPa", "reservoir=tank", "!--component"]),
    (SW + ["--set", "sensor.tau_p=0.01"], ["--set sensor.tau_p=0.01", "sensors=lag"]),
]


def _id(argv):
    return " ".join(a if a else "''" for a in argv)[:90]


@pytest.mark.parametrize("argv, needles", CLI, ids=[_id(a) for a, _ in CLI])
def test_cli_bad_input(workdir, capsys, argv, needles):
    """Exit 2, one stderr line naming the quantity and its range, no traceback, nothing left behind.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    rc = main(list(argv))
    out, err = capsys.readouterr()
    assert rc == 2, (rc, out, err)
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith("hydrogrip"), err
    assert "Traceback" not in err
    for n in needles:
        if n.startswith("!"):
            assert n[1:] not in err, (n, err)
        else:
            assert n in err, (n, err)
    _flags_exist(argv, err)


def _flags_exist(argv, err):
    """Every ``--flag`` a message names is an option of that command (the current spelling or an alias the user
    typed): advice never points at a flag the command does not have (issue 31: --allow-above-fem)."""
    import argparse
    import re

    from hydrogrip.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    sp = sub.choices.get(argv[0])
    if sp is None:
        return
    known = {s for a in sp._actions for s in a.option_strings}
    for f in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", err):
        assert f in known, (f, argv[0], err)


def test_sweep_dask_missing_names_the_extra(workdir, capsys, monkeypatch):
    """`sweep --dask` without dask installed: one line naming the extra (checked before any work).

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    monkeypatch.setitem(sys.modules, "dask", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    rc = main(SW + ["--dask", "tcp://127.0.0.1:1"])
    out, err = capsys.readouterr()
    assert rc == 2 and err.count("\n") == 1 and 'pip install "hydrogrip[dask]"' in err


def test_catalogue_size():
    """The issue asks for at least 150 cases across the CLI and the API.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    assert len(CLI) + len(API) + 1 >= 150
    assert len(CLI) - CLI.index((PH + ["--component", "object=none"],
                                 ["--component object=none", "object=body", "needs an object"])) >= 40  # issue 31


# ---------------------------------------------------------------------------------------------
# The Python API: the same words (quantity, unit, range) as an InputError
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sm():
    from hydrogrip.dynamics.static_model import StaticModel

    return StaticModel("paper", "fem")


@pytest.fixture(scope="module")
def grasp_model():
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    return PlantModel(Fidelity.named("minimal", object="weight-contact"))


def _api_cases():
    from hydrogrip import closed_loop, cmd_control, cmd_static, scenes
    from hydrogrip.dynamics.simulate import Stepper, simulate
    from hydrogrip.controllers.sweep import parse_range, sweep
    from hydrogrip.controllers.tuning import tune
    from hydrogrip.dynamics.plant import PlantParams
    from hydrogrip.dynamics.simulate import SimOptions, check_horizon
    from hydrogrip.dynamics.static_model import PAPER, joint_weights, resolve_params
    from hydrogrip.fmu.controller import controller_spec
    from hydrogrip.fmu.spec import plant_spec

    R = "[0, 3.14159] rad (= [0, 180] deg)"
    P = "[0, inf) Pa (= [0, inf) MPa)"
    return [
        # StaticModel: every public method, SI arguments
        ("max_payload MPa/deg", lambda s, g: s.max_payload(2, 40), ["StaticModel.max_payload: theta", R,
                                                                    "the Python API takes rad", "40 deg = 0.698"]),
        ("max_payload P<0", lambda s, g: s.max_payload(-1e6, 0.7), ["StaticModel.max_payload: P", "pressure", P]),
        ("max_payload P=inf", lambda s, g: s.max_payload(math.inf, 0.7), ["P", "not a finite number", P]),
        ("max_payload None", lambda s, g: s.max_payload(None, 0.7), ["P", "None", P]),
        ("max_payload theta None", lambda s, g: s.max_payload(2e6, None), ["theta", R]),
        ("max_payload nan", lambda s, g: s.max_payload(2e6, math.nan), ["theta", "not a finite number"]),
        ("max_payload str", lambda s, g: s.max_payload("2", "x"), ["theta", R]),
        ("max_payload array", lambda s, g: s.max_payload(2e6, [0.5, 7.0]), ["theta[…]", "7", R]),
        ("payload_window", lambda s, g: s.payload_window(2e6, 200), ["StaticModel.payload_window: theta", R]),
        ("payload_map theta", lambda s, g: s.payload_map([0.1, 50], [1e6]), ["payload_map: theta_grid", R]),
        ("payload_map P", lambda s, g: s.payload_map([0.5], [-1]), ["payload_map: P_grid", P]),
        ("grasp_window m<0", lambda s, g: s.grasp_window(-3, 0.7), ["grasp_window: m", "object mass", "[0, 1000] kg"]),
        ("grasp_window theta", lambda s, g: s.grasp_window(2, -0.7), ["grasp_window: theta", R]),
        ("f theta<0", lambda s, g: s.f(-0.1), ["StaticModel.f: theta", R]),
        ("f deg", lambda s, g: s.f(70), ["StaticModel.f: theta", "70 deg"]),
        ("f None", lambda s, g: s.f(None), ["StaticModel.f: theta", "None"]),
        ("zeta_f", lambda s, g: s.zeta_f(-1), ["zeta_f: theta", R]),
        ("zeta_r", lambda s, g: s.zeta_r(10), ["zeta_r: theta", R]),
        ("finger_oil_volume", lambda s, g: s.finger_oil_volume(-1), ["finger_oil_volume: theta", R]),
        ("reservoir_oil_volume", lambda s, g: s.reservoir_oil_volume(7), ["reservoir_oil_volume: theta", R]),
        ("pressure m<0", lambda s, g: s.pressure(0.7, -3, 1.0), ["StaticModel.pressure: m", "[0, 1000] kg"]),
        ("pressure Fx nan", lambda s, g: s.pressure(0.7, 2, math.nan), ["pressure: Fx", "contact force"]),
        ("contact_force P<0", lambda s, g: s.contact_force(0.7, 2, -1), ["contact_force: P", P]),
        ("contact_force m<0", lambda s, g: s.contact_force(0.7, -2, 1e6), ["contact_force: m", "[0, 1000] kg"]),
        ("friction_margin", lambda s, g: s.friction_margin(0.7, -1, 1), ["friction_margin: m", "kg"]),
        ("normal_force", lambda s, g: s.normal_force(40, 2, 1), ["normal_force: theta", R]),
        ("tip", lambda s, g: s.tip(10), ["StaticModel.tip: theta", R]),
        ("tip None", lambda s, g: s.tip(None), ["tip: theta"]),
        # tune and the command-level API
        ("tune mass<0", lambda s, g: tune(g, mass=-3), ["tune: mass", "object mass", "[0, 1000] kg"]),
        ("tune theta deg", lambda s, g: tune(g, theta=60.0), ["tune: theta", "rad", "60 deg = 1.0472"]),
        ("tune rate", lambda s, g: tune(g, rate_hz=0.0), ["tune: rate_hz", "[1, 1e+06] Hz"]),
        ("tune None", lambda s, g: tune(g, mass=None), ["tune: mass", "None"]),
        ("run_tune angle", lambda s, g: cmd_control.run_tune(0.0, 2.0), ["--angle-deg", "[1, 179] deg"]),
        ("run_tune mass", lambda s, g: cmd_control.run_tune(60.0, -3.0), ["--mass-kg", "[0, 1000] kg"]),
        ("static.evaluate angle", lambda s, g: cmd_static.evaluate(0, 2), ["--angle-deg", "(0, 180] deg"]),
        ("static.evaluate P", lambda s, g: cmd_static.evaluate(40, 25), ["--pressure-mpa", "[0, 20] MPa"]),
        ("static.evaluate m", lambda s, g: cmd_static.evaluate(40, 2, -1), ["--mass-kg", "[0, 1000] kg"]),
        ("parse_range", lambda s, g: parse_range("-1:2:3", "kp"), ["--kp", "finite and >= 0"]),
        # options, horizons, scenes
        ("SimOptions rtol", lambda s, g: SimOptions(rtol=0.0), ["SimOptions.rtol (relative tolerance)", "[1e-14, 0.5]"]),
        ("SimOptions atol", lambda s, g: SimOptions(atol=-1.0), ["SimOptions.atol", "[1e-16, 1]"]),
        ("SimOptions dt_out", lambda s, g: SimOptions(dt_out=0.0), ["SimOptions.dt_out", "[1e-07, 10000] s"]),
        ("SimOptions fixed_step", lambda s, g: SimOptions(fixed_step=0.0), ["SimOptions.fixed_step", "s"]),
        ("SimOptions max_step", lambda s, g: SimOptions(max_step=-1.0), ["SimOptions.max_step", "(0, 10000] s"]),
        ("SimOptions steps", lambda s, g: SimOptions(max_num_steps=0), ["SimOptions.max_num_steps", "[1, 1e+12]"]),
        ("SimOptions steps float", lambda s, g: SimOptions(max_num_steps=2.5), ["max_num_steps", "whole number"]),
        ("SimOptions solver", lambda s, g: SimOptions(solver="euler"), ["solver 'euler'", "cvodes"]),
        ("check_horizon", lambda s, g: check_horizon(-1.0), ["t_end (simulation horizon)", "(0, 1e+10] s"]),
        ("check_horizon None", lambda s, g: check_horizon(None), ["t_end", "None"]),
        ("scenes.run t_end", lambda s, g: scenes.run("free-bending", t_end=-1), ["t_end", "(0, 1e+10] s"]),
        ("scenes.run memory", lambda s, g: scenes.run("free-bending", t_end=1e9), ["samples", "memory limit"]),
        ("scenes.run current", lambda s, g: scenes.run("free-bending", current=-1.0), ["current", "[0, 100] A"]),
        ("scenes.run theta_hold", lambda s, g: scenes.run("payload-hold", theta_hold=100.0),
         ["theta_hold", "(0, 180] deg"]),
        ("scenes.run unknown", lambda s, g: scenes.run("free-bending", nonsense=1.0), ["has no argument", "nonsense"]),
        ("scenes.get", lambda s, g: scenes.get("free-bend"), ["unknown scene 'free-bend'"]),
        # parameters
        ("PlantParams.named", lambda s, g: PlantParams.named("papr"), ["unknown parameter set 'papr'", "paper"]),
        ("with_overrides key", lambda s, g: PlantParams().with_overrides({"pump.K_lek": 1}),
         ["no parameter 'K_lek'", "did you mean 'K_leak'"]),
        ("with_overrides group", lambda s, g: PlantParams().with_overrides({"pmp.K_leak": 1}), ["unknown group 'pmp'"]),
        ("with_overrides range", lambda s, g: PlantParams().with_overrides({"motor.i_max": -1}),
         ["MotorParams.i_max", "A"]),
        ("GripperParams.replace", lambda s, g: PAPER.replace(a=-1.0), ["GripperParams.a = -1 m", "[0.0005, 0.05] m"]),
        ("GripperParams.replace None", lambda s, g: PAPER.replace(a=None), ["GripperParams.a", "None"]),
        ("joint_weights name", lambda s, g: joint_weights("femm"), ["unknown name 'femm'"]),
        ("joint_weights count", lambda s, g: joint_weights([0.5, 0.5]), ["2 values given"]),
        ("resolve_params", lambda s, g: resolve_params("papr"), ["unknown parameter set 'papr'"]),
        ("resolve_params type", lambda s, g: resolve_params(42), ["must be a set name"]),
        # the plant and its integrators
        ("operating_point deg", lambda s, g: g.operating_point(60.0), ["operating_point: theta", R, "60 deg"]),
        ("operating_point <0", lambda s, g: g.operating_point(-0.1), ["operating_point: theta", R]),
        ("operating_point None", lambda s, g: g.operating_point(None), ["operating_point: theta", "None"]),
        ("rest_state nan", lambda s, g: g.rest_state(math.nan), ["rest_state: i_cmd = nan A", "[-1000, 1000] A"]),
        ("rest_state huge", lambda s, g: g.rest_state(1e9), ["rest_state: i_cmd", "[-1000, 1000] A"]),
        ("rest_state guess deg", lambda s, g: g.rest_state(1.0, theta_guess=(0.0, 150.0)),
         ["rest_state: theta_guess", R, "150 deg"]),
        ("rest_state guess order", lambda s, g: g.rest_state(1.0, theta_guess=(1.0, 0.5)), ["lo < hi", "rad"]),
        ("simulate t_end", lambda s, g: simulate(g, g.rest_state(0.0)[0], {}, -1.0), ["t_end", "(0, 1e+10] s"]),
        ("simulate x0", lambda s, g: simulate(g, [0.0], {}, 1.0), ["x0 has 1 values"]),
        ("simulate memory", lambda s, g: simulate(g, g.rest_state(0.0)[0], {}, 1e9),
         ["simulate would store about 1e+12 samples", "memory limit", "lengthen dt_out"]),
        ("Stepper dt", lambda s, g: Stepper(g, 0.0), ["dt = 0", "> 0"]),
        # the FMU API: checked before any code is generated
        ("plant_spec stop_time", lambda s, g: plant_spec(g, stop_time=-1.0),
         ["plant_spec: stop_time", "(0, 1e+06] s"]),
        ("plant_spec identifier", lambda s, g: plant_spec(g, identifier="my plant"), ["identifier 'my plant'", "C identifier"]),
        ("plant_spec x0", lambda s, g: plant_spec(g, x0=[0.0], u0=[0.0]), ["plant_spec: x0", "finite values"]),
        ("controller_spec stop_time", lambda s, g: controller_spec(closed_loop.make_controller(
            g, closed_loop._COMMON), stop_time=math.nan),
         ["controller_spec: stop_time", "not a finite number"]),
        ("sweep kp nan", lambda s, g: sweep(closed_loop.sweep_problem("disturbance", t_end=0.3), [math.nan], [1.0]),
         ["sweep: kp_values", "not a finite number", "[0, 1e+10] Pa/rad"]),
        ("sweep workers", lambda s, g: sweep(closed_loop.sweep_problem("disturbance", t_end=0.3), [1e6], [1e5],
                                             workers=0), ["sweep: workers", "[1, 1024]"]),
        ("sweep chunk", lambda s, g: sweep(closed_loop.sweep_problem("disturbance", t_end=0.3), [1e6], [1e5],
                                           chunk_size=2.5), ["sweep: chunk_size", "whole number"]),
        ("sweep_problem scene", lambda s, g: closed_loop.sweep_problem("free-bending"), ["cannot be swept"]),
        ("sweep_problem push", lambda s, g: closed_loop.sweep_problem("disturbance", push=1e6),
         ["push", "[-100000, 100000] N"]),
    ]


API = _api_cases()


@pytest.mark.parametrize("name, call, needles", API, ids=[c[0] for c in API])
def test_api_bad_input(sm, grasp_model, name, call, needles):
    """InputError (a ValueError) with the quantity, its unit and valid range — the CLI's words.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    with pytest.raises(InputError) as e:
        call(sm, grasp_model)
    msg = str(e.value)
    assert "\n" not in msg
    for n in needles:
        assert n in msg, (n, msg)


def test_api_good_values_still_work(sm):
    """The checks refuse only what is outside the range: the paper's operating point passes (the paper: a
    payload above 20 kg at 3.5 MPa), and the ends of the ranges (θ = 0, P = 0) are accepted.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    assert float(sm.max_payload(3.5e6, math.radians(40))) > 20.0
    assert math.isfinite(float(sm.f(0.0))) and math.isfinite(float(sm.f(math.pi)))
    assert sm.payload_map([0.0, 0.5], [0.0, 4e6])[1].shape == (2, 2)


# ---------------------------------------------------------------------------------------------
# Warnings: results outside the validated domain are computed, and say so (text and JSON)
# ---------------------------------------------------------------------------------------------
def test_static_above_fem_checked_pressure_warns(capsys):
    """Above 4 MPa (the paper's FEM check ends there) the result carries a warning; at 2 MPa it does not.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    import json

    assert main(["static", "--angle-deg", "40", "--pressure-mpa", "6", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert any("4 MPa" in w and "FEM" in w for w in d["warnings"])
    assert main(["static", "--angle-deg", "40", "--pressure-mpa", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["warnings"] == []
    assert main(["static", "--angle-deg", "40", "--pressure-mpa", "6"]) == 0
    assert "warning: differential pressure 6 MPa is above the 4 MPa" in capsys.readouterr().out


def test_static_negative_friction_margin_warns(capsys):
    """A mass outside the grasp window at (θ, P): margin < 0, held = no, and a warning says it slips.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    import json

    assert main(["static", "--angle-deg", "40", "--pressure-mpa", "0.1", "--mass-kg", "20", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["friction_margin_n"] < 0 and d["holds"] is False
    assert any("friction margin" in w and "slips" in w for w in d["warnings"])


def test_push_outside_the_horizon_warns():
    """The disturbance pushes at 1 s: a 0.5 s horizon has no push — a warning, not a silent '0 deviation'.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    from hydrogrip import scenes

    w = scenes.check_work(scenes.get("disturbance"), _FakeModel(), {"push": 20.0, "push_start": 1.0,
                                                                    "push_duration": 1.0, "rate_hz": 1000.0},
                          None, 0.5)
    assert len(w) == 1 and "after the horizon 0.5 s" in w[0]
    w = scenes.check_work(scenes.get("disturbance"), _FakeModel(), {"push": 20.0, "push_start": 1.0,
                                                                    "push_duration": 1.0, "rate_hz": 1000.0},
                          None, 1.5)
    assert len(w) == 1 and "cut by the horizon" in w[0]
    assert scenes.check_work(scenes.get("disturbance"), _FakeModel(), {"push": 20.0, "push_start": 1.0,
                                                                       "push_duration": 1.0, "rate_hz": 1e3},
                             None, 5.0) == []


class _FakeModel:
    n_states, inputs, outputs = 10, [0, 1], [0] * 12


# ---------------------------------------------------------------------------------------------
# Outputs: all or none, and the one rule for existing files
# ---------------------------------------------------------------------------------------------
def test_force_replaces_and_failed_plot_keeps_the_old_csv(tmp_path, monkeypatch, capsys):
    """With --force an existing CSV is replaced — but only when every output succeeds: a plot that fails
    after the CSV is written leaves the old CSV untouched and no temporary (all or none).

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    from hydrogrip import plotting

    old = tmp_path / "run.csv"
    old.write_text("old\n")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plotting, "plot_timeseries", boom)
    rc = main(["simulate", "payload-hold", "--t-end-s", "0.01", "--quiet", "--force", "--out", str(old),
               "--plot", str(tmp_path / "run.png")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "No space left on device" in err and "no output was written" in err
    assert old.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    monkeypatch.undo()
    assert main(["simulate", "payload-hold", "--t-end-s", "0.01", "--quiet", "--force", "--out", str(old)]) == 0
    assert old.read_text().startswith("t [s],")


# ---------------------------------------------------------------------------------------------
# Real processes: exit codes, no traceback, and signals remove the temporaries
# ---------------------------------------------------------------------------------------------
def _run(args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "hydrogrip", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300, **kw)


@pytest.mark.parametrize("argv", [
    ["simulate", "free-bending", "--t-end-s", "1e9", "--dt-out-s", "0.01", "--quiet"],
    ["static", "--angle-deg", "40", "--pressure-mpa", "2", "--w", "-0.2,0,0.1,0.3,0.9"],
    ["export-fmu", "--start-theta-deg", "500", "--out", "x.fmu"],
])
def test_real_process_exit_2_one_line(tmp_path, argv):
    """Check: interface — bad input, outputs and warnings (the catalogue of issue 14)."""
    p = _run(argv, tmp_path)
    assert p.returncode == 2 and p.stdout == "" and "Traceback" not in p.stderr
    assert p.stderr.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_documented_negative_list_form_works(tmp_path):
    """`--w -0.2,0,0.1,0.3,0.8` (the FEM weights typed out) equals `--w fem`: argparse alone would read
    '-0.2,…' as an unknown option.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    a = _run(["static", "--angle-deg", "40", "--pressure-mpa", "2", "--w", "-0.2,0,0.1,0.3,0.8", "--json"], tmp_path)
    b = _run(["static", "--angle-deg", "40", "--pressure-mpa", "2", "--w", "fem", "--json"], tmp_path)
    assert a.returncode == 0 and a.stdout == b.stdout


_STAGED = textwrap.dedent("""
    import signal, sys, time
    # Ctrl-C delivered as at a terminal, also when the suite itself runs in the background (where SIGINT is
    # inherited as ignored, and a polite cleanup leaves an ignored signal ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from hydrogrip.dynamics import fileio
    fileio.install_signal_cleanup()
    target, mode = sys.argv[1], sys.argv[2]
    o = fileio.Outputs()
    o.file(target, "--out")
    def slow_writer(f):
        f.write("partial")
        f.flush()
        print("writing", flush=True)
        time.sleep(120)
    try:
        with o.transaction():
            if mode == "mid-write":
                fileio.write_atomic(target, slow_writer)
            else:
                fileio.write_atomic(target, lambda f: f.write("done"))
                print("staged", flush=True)
                time.sleep(120)
    except KeyboardInterrupt:
        sys.exit(130)
""")


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
@pytest.mark.parametrize("mode", ["mid-write", "staged"])
def test_signal_removes_temporaries(tmp_path, sig, code, mode):
    """SIGTERM / Ctrl-C while a file is half written or staged: the process ends, no temporary and no
    target remain (all or none).

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    target = tmp_path / "out.csv"
    p = subprocess.Popen([sys.executable, "-c", _STAGED, str(target), mode], stdout=subprocess.PIPE, text=True,
                         cwd=tmp_path)
    line = p.stdout.readline()
    assert line.strip() in ("writing", "staged")
    assert [q.name for q in tmp_path.iterdir() if q.name.startswith(".tmp-")]  # the temporary exists now
    p.send_signal(sig)
    assert p.wait(timeout=60) == code
    assert list(tmp_path.iterdir()) == []


def test_sigterm_during_a_simulation_leaves_nothing(tmp_path):
    """A real `hydrogrip simulate … --out` killed with SIGTERM while it integrates: exit 143, no file.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    p = subprocess.Popen([sys.executable, "-m", "hydrogrip", "simulate", "free-bending", "--t-end-s", "600",
                          "--quiet", "--out", "run.csv"], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    time.sleep(2.5)
    p.send_signal(signal.SIGTERM)
    rc = p.wait(timeout=120)
    err = p.stderr.read()
    assert rc in (0, 143, -signal.SIGTERM), (rc, err)
    assert "Traceback" not in err
    left = [q.name for q in tmp_path.iterdir()]
    if left:               # the run committed before the signal landed: all, not none — then the whole file
        assert left == ["run.csv"], left
        rows = (tmp_path / "run.csv").read_text().splitlines()
        assert rows[0].startswith("t [s],") and float(rows[-1].split(",")[0]) == pytest.approx(600.0)


def test_docs_ranges_are_generated_from_the_declaration():
    """docs/ranges.md is the one declaration printed (quantities, scene arguments, units): regenerate it
    with `python -m hydrogrip.cmdutil > docs/ranges.md` when a range changes.

    Check: interface — bad input, outputs and warnings (the catalogue of issue 14).
    """
    from pathlib import Path

    from hydrogrip.cmdutil import ranges_markdown

    doc = Path(__file__).resolve().parents[1] / "docs" / "ranges.md"
    assert doc.read_text() == ranges_markdown()


def test_controller_ranges_are_declared_once():
    """Every command-line flag that sets a controller parameter takes that parameter's own unit and range
    (no second copy: the flag, the API and the error message cannot disagree), and the angle gains' range
    is the one of the shared quantities that `hydrogrip tune`/`sweep` check.

    Check: interface — one declaration of ranges (issue 11 item 5).
    """
    import dataclasses

    from hydrogrip import closed_loop  # noqa: F401  (registers the controller's scene arguments)
    from hydrogrip import scenes
    from hydrogrip.controllers.control_law import AngleGains, ControllerParams, PressureGains
    from hydrogrip.dynamics.quantities import QUANTITIES

    def meta(cls, name):
        return next(f for f in dataclasses.fields(cls) if f.name == name).metadata

    pairs = [("kp_p", PressureGains, "kp"), ("ki_p", PressureGains, "ki"), ("p_limit", ControllerParams, "p_limit"),
             ("ref_tau", ControllerParams, "ref_tau"), ("k_speed", ControllerParams, "k_speed")]
    for arg, cls, field in pairs:
        a, m = scenes.ARGS[arg], meta(cls, field)
        assert (a.unit, a.lo, a.hi, a.lo_open) == (m["unit"], m["lo"], m["hi"], m["lo_open"]), arg
    for field in ("kp", "ki"):
        q, m = QUANTITIES[field], meta(AngleGains, field)
        assert (q.unit, q.lo, q.hi, q.lo_open) == (m["unit"], m["lo"], m["hi"], m["lo_open"]), field
    q, m = QUANTITIES["rate_hz"], meta(ControllerParams, "rate_hz")
    assert (q.lo, q.hi) == (m["lo"], m["hi"])
