"""Mutation testing of the physics and the law (cosmic-ray), one source file per run, on a fast test subset.

Each run copies the package into a scratch layout (``<workdir>/hydrogrip/{dynamics,controllers,fmu}``, the
import paths the editable install maps) so that mutants never touch the work tree, puts that layout first on
``PYTHONPATH``, and lets cosmic-ray mutate one file there in place and run the test subset once per mutant
(``pytest -x``: a mutant is *killed* when a test fails, *survives* when all pass, *incompetent* when the
mutated module does not import). The mutants cosmic-ray proposes are filtered to a mutmut-like operator set
(``KEEP``: ``+``↔``-``, ``*``↔``/``, ``**``→``*``, numbers ±1, comparison boundaries, ``not``, ``and``/``or``,
booleans, unary minus removed, loop bodies skipped, exceptions, decorators); the bitwise swaps on float code
(``*``→``<<`` …) are dropped since they only raise ``TypeError`` and would inflate the score. Of what is left
a seeded random sample of ``--max-mutants`` is run (the machine has two shared cores: a run of 100 mutants
on test_static_model.py takes ≈ 15 min at ``nice 19``), the rest are marked skipped and **not** counted.

Results: ``benchmarks/results/mutation_<target>.json`` (counts, score = killed / (killed + survived), and
every survivor with its line and diff). ``benchmarks/results/mutation.md`` explains each survivor by hand.
Not part of the default test suite (needs the ``mutation`` extra: ``pip install -e .[mutation]``).

Examples
--------
``nice python benchmarks/mutation.py static_model --max-mutants 100``
``python benchmarks/mutation.py control_law --dry-run``   (counts the mutants, runs nothing)
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import pathlib
import random
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

# target -> (file inside the scratch layout, test subset run per mutant)
TARGETS = {
    "static_model": ("hydrogrip/dynamics/static_model.py", ["tests/dynamics/test_static_model.py",
                                                            "tests/test_independent_static_model.py"]),
    # the two slowest tests (long closed-loop runs, 6 s and 4 s alone) left out: seconds per mutant
    "control_law": ("hydrogrip/controllers/control_law.py",
                    ["tests/controllers/test_control_law.py", "-k", "not anti_windup and not emptied_reservoir",
                     "tests/test_independent_control_law.py"]),
}
# the component files whose own tests live beside test_components.py (each ≈ 5 s): run with them too
_LIMIT_TESTS = ["tests/dynamics/test_limits.py"]
_COMPONENT_EXTRA = {"ball": ["tests/dynamics/test_ball.py", "tests/test_independent_ball.py"],
                    "contact": ["tests/dynamics/test_ball.py", "tests/test_independent_ball.py"],
                    "dc_motor": _LIMIT_TESTS, "limits": _LIMIT_TESTS, "relief_valve": _LIMIT_TESTS,
                    "viscosity": _LIMIT_TESTS, "oil_volume": _LIMIT_TESTS, "motor_thermal": _LIMIT_TESTS}
for _name in ("dc_motor", "pump", "reservoir", "oil_volume", "relief_valve", "hose", "finger", "interfaces",
              "viscosity", "limits", "sensors", "motor_thermal", "contact", "ball"):
    TARGETS[f"components/{_name}"] = (f"hydrogrip/dynamics/components/{_name}.py",
                                      ["tests/dynamics/test_components.py", "tests/test_independent_components.py",
                                       "tests/test_component_declarations.py"] + _COMPONENT_EXTRA.get(_name, []))

KEEP = (
    "core/ReplaceBinaryOperator_Add_Sub", "core/ReplaceBinaryOperator_Sub_Add",
    "core/ReplaceBinaryOperator_Mul_Div", "core/ReplaceBinaryOperator_Div_Mul",
    "core/ReplaceBinaryOperator_Pow_Mul",
    "core/NumberReplacer",
    "core/ReplaceComparisonOperator_Lt_LtE", "core/ReplaceComparisonOperator_LtE_Lt",
    "core/ReplaceComparisonOperator_Gt_GtE", "core/ReplaceComparisonOperator_GtE_Gt",
    "core/ReplaceComparisonOperator_Eq_NotEq", "core/ReplaceComparisonOperator_NotEq_Eq",
    "core/ReplaceComparisonOperator_Is_IsNot", "core/ReplaceComparisonOperator_IsNot_Is",
    "core/ReplaceUnaryOperator_Delete_USub", "core/ReplaceUnaryOperator_Delete_Not",
    "core/AddNot", "core/ReplaceAndWithOr", "core/ReplaceOrWithAnd",
    "core/ReplaceTrueWithFalse", "core/ReplaceFalseWithTrue",
    "core/ZeroIterationForLoop", "core/ExceptionReplacer", "core/RemoveDecorator",
)


def build_layout(work: pathlib.Path) -> None:
    """The package as the editable install maps it, plus tests/ and benchmarks/, under ``work``."""
    ign = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.fmu", ".hypothesis", "results")
    shutil.copytree(ROOT / "hydrogrip", work / "hydrogrip", ignore=ign)
    shutil.copytree(ROOT / "dynamics", work / "hydrogrip" / "dynamics", ignore=ign)
    shutil.copytree(ROOT / "controllers", work / "hydrogrip" / "controllers", ignore=ign)
    shutil.copytree(ROOT / "fmu", work / "hydrogrip" / "fmu", ignore=ign)
    shutil.copytree(ROOT / "tests", work / "tests", ignore=ign)
    shutil.copytree(ROOT / "benchmarks", work / "benchmarks", ignore=ign)
    for f in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / f, work / f)
    # the layout's root stands in for the repository root: dynamics/, controllers/ there too (some tests read
    # the sources by path), as links to the copies inside the package, so a mutant is seen by both
    for sub in ("dynamics", "controllers", "fmu"):
        (work / sub).symlink_to(pathlib.Path("hydrogrip") / sub)     # relative: the folder may move


def test_command(tests: list[str]) -> str:
    return "python -B -m pytest -x -q -p no:cacheprovider -p no:randomly " + " ".join(
        f"'{t}'" if " " in t else t for t in tests)


def write_config(work: pathlib.Path, module: str, tests: list[str], timeout: float) -> pathlib.Path:
    cfg = work / "cosmic-ray.toml"
    cfg.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{module}"\n'
        f"timeout = {timeout}\n"
        "excluded-modules = []\n"
        f'test-command = "{test_command(tests)}"\n'
        "[cosmic-ray.distributor]\n"
        'name = "local"\n', encoding="utf-8")
    return cfg


def sample(db_path: pathlib.Path, max_mutants: int, seed: int) -> tuple[int, int, int]:
    """Skip operators outside KEEP, then all but a seeded sample; (proposed, kept, sampled)."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    with use_db(str(db_path), WorkDB.Mode.open) as db:
        items = sorted(db.pending_work_items, key=lambda w: (w.mutations[0].start_pos, w.mutations[0].operator_name,
                                                             w.mutations[0].occurrence))
        kept = [w for w in items if w.mutations[0].operator_name in KEEP]
        drop = [w.job_id for w in items if w.mutations[0].operator_name not in KEEP]
        chosen = kept if len(kept) <= max_mutants else random.Random(seed).sample(kept, max_mutants)
        chosen_ids = {w.job_id for w in chosen}
        drop += [w.job_id for w in kept if w.job_id not in chosen_ids]
        if drop:
            db.set_multiple_results(drop, WorkResult(output="not sampled", worker_outcome=WorkerOutcome.SKIPPED))
        return len(items), len(kept), len(chosen)


def cap(db_path: pathlib.Path, max_mutants: int, seed: int) -> tuple[int, int, int]:
    """Resume: keep at most ``max_mutants`` run in all (completed first), skip the other pending ones."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    with use_db(str(db_path), WorkDB.Mode.open) as db:
        allitems = list(db.work_items)
        done = {item.job_id for item, r in db.completed_work_items if r.worker_outcome != "skipped"}
        pending = sorted(db.pending_work_items, key=lambda w: w.job_id)
        kept = sum(w.mutations[0].operator_name in KEEP for w in allitems)
        room = max(0, max_mutants - len(done))
        if room > len(pending):
            # draw more from the kept operator set: mutants the first run marked "not sampled" go back in
            unsampled = sorted(item.job_id for item, r in db.completed_work_items
                               if r.worker_outcome == "skipped" and r.output == "not sampled"
                               and item.mutations[0].operator_name in KEEP)
            back = random.Random(seed + 1).sample(unsampled, min(room - len(pending), len(unsampled)))
            if back:
                import sqlite3

                con = sqlite3.connect(str(db_path))
                con.executemany("DELETE FROM work_results WHERE job_id = ?", [(j,) for j in back])
                con.commit()
                con.close()
            pending = sorted(db.pending_work_items, key=lambda w: w.job_id)
        keep = set(w.job_id for w in random.Random(seed).sample(pending, min(room, len(pending))))
        drop = [w.job_id for w in pending if w.job_id not in keep]
        if drop:
            db.set_multiple_results(drop, WorkResult(output="not sampled", worker_outcome=WorkerOutcome.SKIPPED))
        return len(allitems), kept, len(done) + len(keep)


def _restore(work: pathlib.Path, module: str) -> None:
    """An interrupted cosmic-ray may leave its last mutant in place: put the work tree's source back."""
    rel = module.replace("hydrogrip/", "", 1)
    shutil.copy2(ROOT / rel, work / module)


def summarise(db_path: pathlib.Path, work: pathlib.Path, module: str) -> dict:
    from cosmic_ray.work_db import WorkDB, use_db

    src = (work / module).read_text(encoding="utf-8").splitlines()
    out = {"killed": 0, "survived": 0, "incompetent": 0, "timeout": 0, "survivors": []}
    with use_db(str(db_path), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome == "skipped":
                continue
            m = item.mutations[0]
            if result.worker_outcome != "normal":      # the mutant did not import / run: incompetent
                out["incompetent"] += 1
            elif result.test_outcome == "killed":
                out["killed"] += 1
            elif result.test_outcome == "incompetent":
                out["incompetent"] += 1
            else:
                out["survived"] += 1
                line = m.start_pos[0]
                out["survivors"].append({"job": item.job_id, "line": line, "operator": m.operator_name,
                                         "occurrence": m.occurrence, "source": src[line - 1].strip(),
                                         "diff": "\n".join(l for l in (result.diff or "").splitlines()
                                                           if l.startswith(("+", "-")) and not l.startswith(("+++", "---")))})
    out["survivors"].sort(key=lambda s: (s["line"], s["operator"]))
    run = out["killed"] + out["survived"]
    out["score"] = out["killed"] / run if run else float("nan")
    return out


def summary_table() -> str:
    """The recorded results as a Markdown table (one row per file)."""
    rows = ["| file | kept mutants | run (sampled) | killed | survived | score | killed on recheck | score after "
            "recheck | left (equivalent) |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for f in sorted(RESULTS.glob("mutation_*.json")):
        d = json.loads(f.read_text(encoding="utf-8"))
        run = d["killed"] + d["survived"]
        rk = len(d.get("recheck", {}).get("killed", [])) if "recheck" in d else None
        after = d.get("score_with_recheck")
        rows.append(f"| {d['module']} | {d['kept_operator_set']} | {run} | {d['killed']} | {d['survived']} | "
                    f"{100 * d['score']:.1f} % | {'—' if rk is None else rk} | "
                    f"{'—' if after is None else f'{100 * after:.1f} %'} | "
                    f"{'—' if rk is None else d['survived'] - rk} |")
    return "\n".join(rows)


def recheck(target: str, module: str, tests: list[str], work: pathlib.Path, keep_work: bool,
            timeout: float = 300.0) -> int:
    """Each survivor of the recorded run, mutated again (cosmic-ray mutate-and-test) and tested with the current
    subset; the JSON gains ``recheck`` (which survivors the current tests kill) and ``score_with_recheck``."""
    out = RESULTS / f"mutation_{target.replace('/', '_')}.json"
    if not out.exists():
        print(f"mutation: --recheck needs {out.relative_to(ROOT)} from an earlier run", file=sys.stderr)
        return 2
    s = json.loads(out.read_text(encoding="utf-8"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        build_layout(work)
        env = dict(os.environ, PYTHONPATH=str(work), PYTHONDONTWRITEBYTECODE="1")
        killed, survived, timed_out = [], [], []
        for sv in s["survivors"]:
            proc = subprocess.Popen(["nice", "-n", "19", "cosmic-ray", "mutate-and-test", module, sv["operator"],
                                     str(sv["occurrence"]), test_command(tests)], cwd=work, env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    start_new_session=True)
            try:                                    # a mutant that hangs the tests is a timeout, not a kill
                stdout, _ = proc.communicate(timeout=timeout)
                try:                                # the worker prints its WorkResult as one JSON line
                    res = json.loads([ln for ln in stdout.splitlines() if ln.startswith("{")][-1])
                    outcome = res.get("test_outcome") or res.get("worker_outcome", "error")
                except (IndexError, ValueError):
                    outcome = "error"
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)  # cosmic-ray and the pytest it started
                proc.communicate()
                outcome = "timeout"
            _restore(work, module)
            (killed if outcome == "killed" else timed_out if outcome == "timeout" else survived).append(sv["job"])
            print(f"{target}: line {sv['line']} {sv['operator']}: {outcome}")
        s["recheck"] = {"tests": tests, "killed": killed, "not_killed": survived, "timeout": timed_out,
                        "timeout_s": timeout, "date": _dt.date.today().isoformat()}
        run = s["killed"] + s["survived"]
        s["score_with_recheck"] = (s["killed"] + len(killed)) / run if run else float("nan")
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(s, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
        tmp.replace(out)
        print(f"{target}: {len(killed)} of {len(s['survivors'])} survivors killed by the current tests; score "
              f"{100 * s['score']:.1f} % -> {100 * s['score_with_recheck']:.1f} % of {run} run")
        return 0
    finally:
        if not keep_work:
            shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("target", choices=sorted(TARGETS) + ["summary"],
                    help="source file to mutate ('summary': print the table of the recorded results)")
    ap.add_argument("--max-mutants", type=int, default=100, help="mutants run (seeded sample; 1..100000, default 100)")
    ap.add_argument("--seed", type=int, default=0, help="sample seed (default 0)")
    ap.add_argument("--timeout", type=float, default=300.0, help="per-mutant test timeout, s (1..3600, default 300)")
    ap.add_argument("--tests", nargs="+", help="override the test subset (paths relative to the repository)")
    ap.add_argument("--workdir", type=pathlib.Path, help="scratch folder (default: a new temp folder, removed)")
    ap.add_argument("--dry-run", action="store_true", help="count the mutants and exit")
    ap.add_argument("--recheck", action="store_true",
                    help="run each survivor recorded in benchmarks/results/mutation_<target>.json again against the "
                         "current test subset (the tests written to kill them) and record the outcome there")
    ap.add_argument("--resume", action="store_true",
                    help="go on with the session in --workdir (an interrupted run); --max-mutants then caps the "
                         "total run, the pending mutants past it are marked skipped")
    args = ap.parse_args(argv)
    if not 1 <= args.max_mutants <= 100000:
        print("mutation: --max-mutants must be in 1..100000 (mutants)", file=sys.stderr)
        return 2
    if not 1.0 <= args.timeout <= 3600.0:
        print("mutation: --timeout must be in 1..3600 s", file=sys.stderr)
        return 2
    if shutil.which("cosmic-ray") is None:
        print("mutation: cosmic-ray not found: pip install -e .[mutation]", file=sys.stderr)
        return 2
    if args.target == "summary":
        print(summary_table())
        return 0
    module, tests = TARGETS[args.target]
    tests = [t for t in (args.tests or tests) if not t.endswith(".py") or (ROOT / t).exists()]
    keep_work = args.workdir is not None
    work = args.workdir or pathlib.Path(tempfile.mkdtemp(prefix="hydrogrip-mutation-"))
    if args.recheck:
        return recheck(args.target, module, tests, work, keep_work, args.timeout)
    if args.resume:
        if not (keep_work and (work / "session.sqlite").exists()):
            print("mutation: --resume needs --workdir with the session.sqlite of an earlier run", file=sys.stderr)
            return 2
    elif work.exists() and any(work.iterdir()):
        print(f"mutation: --workdir {work} must be empty or absent", file=sys.stderr)
        return 2
    work.mkdir(parents=True, exist_ok=True)
    try:
        cfg = work / "cosmic-ray.toml"
        db = work / "session.sqlite"
        env = dict(os.environ, PYTHONPATH=str(work), PYTHONDONTWRITEBYTECODE="1")
        if args.resume:
            proposed, kept, chosen = cap(db, args.max_mutants, args.seed)
            _restore(work, module)
        else:
            build_layout(work)
            cfg = write_config(work, module, tests, args.timeout)
            subprocess.run(["cosmic-ray", "init", str(cfg), str(db)], cwd=work, env=env, check=True)
            proposed, kept, chosen = sample(db, args.max_mutants, args.seed)
        print(f"{args.target}: {proposed} mutants proposed, {kept} in the kept operator set, {chosen} sampled")
        if args.dry_run:
            return 0
        base = subprocess.run(shlex.split(test_command(tests)), cwd=work, env=env, capture_output=True, text=True)
        if base.returncode != 0:
            print(f"mutation: the unmutated test subset fails:\n{base.stdout[-2000:]}", file=sys.stderr)
            return 1
        t0 = _dt.datetime.now()
        subprocess.run(["nice", "-n", "19", "cosmic-ray", "exec", str(cfg), str(db)], cwd=work, env=env, check=True)
        s = summarise(db, work, module)
        s.update({"target": args.target, "module": module.replace("hydrogrip/", "", 1), "tests": tests,
                  "proposed": proposed, "kept_operator_set": kept, "sampled": chosen, "seed": args.seed,
                  "operators": list(KEEP), "tool": "cosmic-ray " + subprocess.run(
                      ["cosmic-ray", "--version"], capture_output=True, text=True).stdout.split()[-1],
                  "wall_s": round((_dt.datetime.now() - t0).total_seconds(), 1),
                  "date": _dt.date.today().isoformat()})
        RESULTS.mkdir(parents=True, exist_ok=True)
        out = RESULTS / f"mutation_{args.target.replace('/', '_')}.json"
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(s, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
        tmp.replace(out)
        print(f"{args.target}: killed {s['killed']}, survived {s['survived']}, incompetent {s['incompetent']} "
              f"of {chosen} run; score {100 * s['score']:.1f} % -> {out.relative_to(ROOT)}")
        return 0
    finally:
        if not keep_work:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
