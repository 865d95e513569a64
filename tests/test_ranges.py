"""Ranges once, for real (issue 30 item 6): every number flag of every command takes its range from the one
declaration (``dynamics/quantities.py`` or a scene argument), checked by walking every sub-command's parser.

Check: interface — each flag's argparse type carries the Quantity it was made from; that Quantity must be the
declaration of its key (same unit, range, ends, whole-number rule), the parser must accept the declared ends
and refuse a value just beyond them (probed through the parser's own type function, values computed here from
the declaration's numbers), the help must print that range, and one flag spelled alike in several commands
must have one declaration (or be listed, with its reason, in ``cmdutil.PER_COMMAND_FLAGS``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re

import pytest

from hydrogrip import scenes
from hydrogrip.cli import build_parser, main
from hydrogrip.cmdutil import PER_COMMAND_FLAGS, declaration, flag_table, number_flags
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.quantities import QUANTITIES as Q

_FIELDS = ("unit", "shown", "lo", "hi", "lo_open", "hi_open", "integer")


def _sig(q):
    return tuple(getattr(q, f) for f in _FIELDS)


def mismatches(rows) -> list[str]:
    """Every (command, flag, quantity) whose quantity is missing or differs from its key's declaration."""
    bad = []
    for cmd, flag, q in rows:
        if q is None:
            bad.append(f"{cmd} {flag}: typed without a declared quantity")
            continue
        try:
            d = declaration(q.name)
        except KeyError:
            bad.append(f"{cmd} {flag}: key '{q.name}' is declared nowhere (a range made up in the command)")
            continue
        if _sig(q) != _sig(d):
            diff = {f: (getattr(q, f), getattr(d, f)) for f in _FIELDS if getattr(q, f) != getattr(d, f)}
            bad.append(f"{cmd} {flag}: range differs from the declaration of '{q.name}': {diff}")
    return bad


def _subparsers():
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


SUBS = _subparsers()
ROWS = flag_table()


def test_the_walk_sees_every_command_and_many_flags():
    """The walk is not empty: every sub-command that takes numbers is in it, with more than 90 flags in all.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    cmds = {c for c, _, _ in ROWS}
    assert {"simulate", "tune", "sweep", "demo", "montecarlo", "optimize", "calibrate", "export-fmu",
            "check-fmu", "export-ssp", "static"} <= cmds
    assert len(ROWS) > 90


@pytest.mark.parametrize("cmd", sorted(SUBS))
def test_every_number_flag_takes_its_range_from_its_declaration(cmd):
    """Check: interface — every flag's range against its one declaration, through the parsers"""
    rows = [(c, f, q) for c, f, q in ROWS if c == cmd]
    assert mismatches(rows) == []


def test_the_comparison_fails_on_a_narrowed_copy_and_on_a_bare_int():
    """The defects this issue named: montecarlo's old ``--push-n`` (±10 kN, a copy narrowed in the command, while
    the declaration says ±100 kN) and a flag typed ``int`` (its range checked nowhere) are both reported.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    narrowed = Q["push"].with_(lo=-1e4, hi=1e4)
    p = argparse.ArgumentParser()
    p.add_argument("--push-n", type=narrowed.argtype("--push-n"))
    p.add_argument("--n-angles", type=int)
    rows = [("toy", f, getattr(a.type, "quantity", None)) for f, a in number_flags(p)]
    bad = mismatches(rows)
    assert len(bad) == 2
    assert "--push-n" in bad[0] and "'push'" in bad[0]
    assert "--n-angles" in bad[1]


def _probe_values(q):
    """``[(text, accepted?)]`` at the declared ends, in the unit typed, computed from the declaration's SI numbers."""
    out = []
    for end, is_open, sign in ((q.lo, q.lo_open, -1.0), (q.hi, q.hi_open, +1.0)):
        if not math.isfinite(end):
            continue
        typed = float(q.from_si(end))
        step = 1.0 if q.integer else max(abs(typed), 1.0) * 1e-6
        out.append((f"{typed:.12g}", not is_open))
        out.append((f"{typed + sign * step:.12g}", False))  # beyond the end
        if is_open:
            out.append((f"{typed - sign * step:.12g}", True))  # just inside an open end
    return out


def _accepts(action, text) -> bool:
    n = getattr(action.type, "count", None)  # a list flag of a fixed count (--angle-range-deg LO,HI)
    try:
        action.type(",".join([text] * n) if n else text)
        return True
    except argparse.ArgumentTypeError:
        return False


@pytest.mark.parametrize("cmd", sorted(SUBS))
def test_the_parser_enforces_the_declared_range(cmd):
    """Probe each flag's parse function at its declaration's ends: the end itself (accepted when closed), a value
    beyond (refused) and, at an open end, a value just inside (accepted).
    Check: interface — every flag's range against its one declaration, through the parsers"""
    wrong = []
    probed = 0
    for flag, a in number_flags(SUBS[cmd]):
        q = getattr(a.type, "quantity", None)
        assert q is not None, flag
        for text, ok in _probe_values(declaration(q.name)):
            probed += 1
            if _accepts(a, text) != ok:
                wrong.append(f"{flag} {text}: {'refused' if ok else 'accepted'}")
    assert wrong == []
    if any(True for _ in number_flags(SUBS[cmd])):
        assert probed > 0


@pytest.mark.parametrize("cmd", sorted(SUBS))
def test_help_prints_the_declared_range(cmd):
    """Check: interface — every flag's range against its one declaration, through the parsers"""
    missing = [flag for flag, a in number_flags(SUBS[cmd])
               if declaration(a.type.quantity.name).range_text() not in (a.help or "")]
    assert missing == []


def test_one_flag_one_declaration_across_commands():
    """A flag spelled alike in several commands has one key, except those listed with a reason; the list is exact
    (an entry whose flag has only one key left is stale).
    Check: interface — every flag's range against its one declaration, through the parsers"""
    keys: dict[str, set] = {}
    for _, flag, q in ROWS:
        keys.setdefault(flag, set()).add(q.name)
    several = {f for f, k in keys.items() if len(k) > 1}
    assert several == set(PER_COMMAND_FLAGS)
    # the flags of this issue: --push-n and --theta-ref-deg are one declaration everywhere now
    assert keys["--push-n"] == {"push"}
    assert keys["--theta-ref-deg"] == {"theta_ref"}


def test_a_key_in_both_tables_is_declared_alike():
    """A key that is both a shared quantity and a scene argument (mass, kp, push, seed …) has one range.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    scenes.names()
    both = set(Q) & set(scenes.ARGS)
    assert {"mass", "kp", "ki", "push", "rate_hz", "seed"} <= both
    assert [k for k in both if _sig(Q[k]) != _sig(scenes.ARGS[k].quantity)] == []


# --- the two known defects, through the CLI -----------------------------------------------------------------
def _parse(argv):
    return build_parser().parse_args(argv)


def test_montecarlo_push_takes_simulates_range():
    """``montecarlo --push-n`` was refused above 10 kN while ``simulate --push-n`` took 100 kN; both take the
    declaration's ±100 kN now, and both refuse 100.001 kN with the same range in the message.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    assert _parse(["montecarlo", "--vary", "x", "--push-n", "50000"]).push_n == 50000.0
    assert _parse(["simulate", "disturbance", "--push-n", "50000"]).scene_arg_push == 50000.0
    assert _parse(["montecarlo", "--vary", "x", "--push-n", "-100000"]).push_n == -100000.0


@pytest.mark.parametrize("cmd", [["montecarlo", "--vary", "x"], ["simulate", "disturbance"], ["sweep", "--kp", "1",
                                                                                             "--ki", "1", "--out", "o"]])
def test_push_beyond_the_declaration_is_refused_alike(cmd, capsys):
    """Check: interface — every flag's range against its one declaration, through the parsers"""
    with pytest.raises(SystemExit) as e:
        _parse(cmd + ["--push-n", "100001"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--push-n" in err and "[-100000, 100000] N" in err


def test_tune_phase_margin_90_is_refused_while_parsing_with_the_range_the_api_uses(capsys):
    """``tune --pm-deg 90`` passed argparse ((0, 90] was declared) and then failed in ``Specs`` with another
    message ((0, 90)); now the parser refuses it, exit 2, one line with the range, and ``Specs`` refuses the same
    value with the same range text (it checks with the same declaration), while 89.9 passes both.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    assert main(["tune", "--pm-deg", "90"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 2 and "Traceback" not in "".join(err)  # usage line + one error line
    assert "(0, 90) deg" in err[-1] and "--pm-deg" in err[-1]
    from hydrogrip.controllers.tuning import Specs

    with pytest.raises(InputError, match=r"valid range \(0, 90\) deg"):
        Specs(phase_margin_deg=90.0)
    assert Specs(phase_margin_deg=89.9).phase_margin_deg == 89.9
    assert _parse(["tune", "--pm-deg", "89.9"]).pm_deg == 89.9
    with pytest.raises(InputError, match=r"valid range \(0, 60\)"):
        Specs(gain_margin_db=60.0)


# --- optimize --bounds: the design variable's parameter declaration -------------------------------------------
def _declared_param_range(name):
    """The parameter's declared range read from its dataclass field (``param(default, unit, lo, hi, …)``)."""
    from hydrogrip.dynamics.plant import PlantParams

    g, f = name.split(".")
    cls = type(getattr(PlantParams(), g))
    fld = next(x for x in dataclasses.fields(cls) if x.name == f)
    return fld.metadata["lo"], fld.metadata["hi"], fld.metadata["lo_open"]


def _problem(bounds_text):
    from hydrogrip.cmd_design import problem_from_args

    return problem_from_args(_parse(["optimize", "--bounds", bounds_text]))


@pytest.mark.parametrize("name", ["gripper.a", "gripper.V0", "pump.D_r", "motor.K_t"])
def test_optimize_bounds_take_the_parameters_declared_range(name):
    """``--bounds`` was checked only for 0 < low < high; now each end must lie in the parameter's own declared
    range (read here from the dataclass field), refused beyond it with that range in the message.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    from hydrogrip.design import VARIABLES
    from hydrogrip.dynamics import units

    lo, hi, lo_open = _declared_param_range(name)
    disp = VARIABLES[name].display
    inside_lo = (lo * (1 + 1e-6) if lo > 0 else hi * 1e-6) if lo_open else lo
    ok = _problem(f"{name}={units.from_si(inside_lo, disp)!r}:{units.from_si(hi, disp)!r}")
    assert ok.var_bounds(name)[1] == pytest.approx(hi, rel=1e-9)
    with pytest.raises(InputError, match="valid range") as e:
        _problem(f"{name}={units.from_si(inside_lo, disp):.12g}:{units.from_si(hi * 1.01, disp):.12g}")
    assert name in str(e.value)
    with pytest.raises(InputError, match="low < high"):
        b = VARIABLES[name]
        _problem(f"{name}={units.from_si(b.hi, disp):.12g}:{units.from_si(b.lo, disp):.12g}")


def test_the_default_design_bounds_lie_in_the_parameters_declared_ranges():
    """Check: interface — every flag's range against its one declaration, through the parsers"""
    from hydrogrip.design import VARIABLES

    for name, v in VARIABLES.items():
        lo, hi, lo_open = _declared_param_range(name)
        assert (v.lo > lo if lo_open else v.lo >= lo) and v.hi <= hi, name


def test_optimize_lists_are_checked_element_by_element(capsys):
    """--masses-kg and --angle-range-deg were parsed by hand with their own limits; each element is now checked
    by the declaration while parsing (exit 2, the range in the line).
    Check: interface — every flag's range against its one declaration, through the parsers"""
    for argv, rng in ((["--masses-kg", "2,0"], "(0, 1000] kg"), (["--angle-range-deg", "40,151"], "(0, 150] deg"),
                      (["--angle-range-deg", "40"], "(0, 150] deg")):
        with pytest.raises(SystemExit) as e:
            _parse(["optimize"] + argv)
        assert e.value.code == 2
        assert rng in capsys.readouterr().err
    args = _parse(["optimize", "--masses-kg", "1,2.5", "--angle-range-deg", "30,150"])
    assert args.masses_kg == [1.0, 2.5] and args.angle_range_deg == [30.0, 150.0]


def test_loop_options_take_the_declared_ranges(capsys):
    """The closed loop's options (``LoopOptions``) had their own literal ranges; they check with the declaration
    now, so ``simulate --substeps`` and ``LoopOptions(substeps=…)`` accept and refuse the same values with the
    same range text.
    Check: interface — every flag's range against its one declaration, through the parsers"""
    from hydrogrip.controllers.loop import LoopOptions

    q = Q["substeps"]
    assert LoopOptions(substeps=int(q.hi)).substeps == int(q.hi)
    for bad in (int(q.hi) + 1, 0):
        with pytest.raises(InputError, match=re.escape(q.range_text())):
            LoopOptions(substeps=bad)
        with pytest.raises(SystemExit):
            _parse(["simulate", "disturbance", "--substeps", str(bad)])
        assert q.range_text() in capsys.readouterr().err
    with pytest.raises(InputError, match="whole number"):
        LoopOptions(substeps=2.0)
    for kw, key in ((dict(tol=0.2), "loop_tol"), (dict(max_substeps=1), "max_substeps"),
                    (dict(engine="fixed", substeps=2, refine=(2, 0)), "refine_samples")):
        with pytest.raises(InputError, match=re.escape(Q[key].range_text())):
            LoopOptions(**kw)
    assert LoopOptions(engine="fixed", substeps=2, refine=(4, 16)).refine == (4, 16)
