"""The batch engine (hydrogrip.controllers.batch): identical rows on every backend, resumable result files.

Independent references: a toy chunk function whose rows are computed here by plain Python (the engine
must return them in item order, whatever the chunking and backend), and, for the real closed-loop study, an
uninterrupted serial run (a killed-and-resumed study's file must equal it byte for byte).
"""

import io
import json
import math
import os
from dataclasses import dataclass

import numpy as np
import pytest

from hydrogrip.controllers import batch
from hydrogrip.dynamics.errors import InputError


@dataclass(frozen=True)
class Toy:
    scale: float


FAIL_AT = {"chunk_first_item": None}


def toy_chunk(problem: Toy, items):
    """Rows for items [i, x]: sin(scale·x) and a per-item integer (pure Python, deterministic)."""
    if FAIL_AT["chunk_first_item"] is not None and items[0][0] == FAIL_AT["chunk_first_item"]:
        raise RuntimeError("killed")
    return [{"i": i, "y": math.sin(problem.scale * x), "even": i % 2 == 0} for i, x in items]


def expected(problem, items):
    return [{"i": i, "y": math.sin(problem.scale * x), "even": i % 2 == 0} for i, x in items]


ITEMS = [[i, 0.1 * i] for i in range(23)]


@pytest.mark.parametrize("chunk_size", [1, 4, 23, 100])
def test_rows_in_item_order_for_any_chunking(chunk_size):
    """Serial and 2 processes return the independently computed rows, in item order, for any chunk size.

    Check: consistency — the rows computed by plain Python here"""
    for workers in (1, 2):
        rows, info = batch.run_study(toy_chunk, Toy(1.3), ITEMS, workers=workers, chunk_size=chunk_size,
                                     progress=False)
        assert rows == expected(Toy(1.3), ITEMS)
        assert info["chunks"] == math.ceil(len(ITEMS) / chunk_size)


def test_chunks_depend_on_run_count_only():
    """The default chunking is a function of the number of runs (so a study resumes with any worker count).

    Check: interface — chunking"""
    assert batch.default_chunk_size(16) == 1
    assert batch.default_chunk_size(1000) == 32
    assert batch.default_chunk_size(10_000) == 200
    assert batch.make_chunks(list(range(5)), 2) == [[0, 1], [2, 3], [4]]


def test_progress_bar_counts_runs():
    """Check: interface — progress bar."""
    buf = io.StringIO()
    batch.run_study(toy_chunk, Toy(1.0), ITEMS[:6], workers=1, chunk_size=2, progress=True, stream=buf, label="toy")
    assert "toy" in buf.getvalue() and "6/6" in buf.getvalue()


def test_bad_arguments_are_refused():
    """Check: interface — errors."""
    with pytest.raises(InputError, match="no runs"):
        batch.run_study(toy_chunk, Toy(1.0), [], progress=False)
    with pytest.raises(InputError, match="workers"):
        batch.run_study(toy_chunk, Toy(1.0), ITEMS, workers=0, progress=False)
    with pytest.raises(InputError, match="chunk size"):
        batch.run_study(toy_chunk, Toy(1.0), ITEMS, chunk_size=0, progress=False)
    assert batch.parse_local_address("tcp://h:1") is None   # only a local[:N] address is parsed
    assert batch.parse_local_address("local:3") == 3 and batch.parse_local_address("local") >= 1
    for bad in ("local:0", "local:x", "local:", "local:1025"):
        with pytest.raises(InputError, match=r"local:'.*\[1, 1024\]"):
            batch.parse_local_address(bad)
    pytest.importorskip("dask.distributed")   # run_study checks for Dask first, then the address
    for bad in ("local:0", "local:x"):
        with pytest.raises(InputError, match=r"local:'.*\[1, 1024\]"):
            batch.run_study(toy_chunk, Toy(1.0), ITEMS, dask_address=bad, progress=False)


def test_killed_study_resumes_to_the_same_file(tmp_path):
    """Raise in the 4th chunk (a kill), then run again: only the missing chunks are computed and the final
    file equals an uninterrupted run's byte for byte; a torn last journal line is ignored.

    Check: interface — resumable result file, byte for byte"""
    ref = tmp_path / "ref.json"
    batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(ref))
    f = tmp_path / "study.json"
    FAIL_AT["chunk_first_item"] = 9
    try:
        with pytest.raises(RuntimeError, match="killed"):
            batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(f))
    finally:
        FAIL_AT["chunk_first_item"] = None
    assert not f.exists()                               # all or none: no result file yet
    journal = f.with_name(f.name + ".partial")
    assert len(journal.read_text().splitlines()) == 1 + 3  # header + chunks 0..2
    with open(journal, "a") as fh:
        fh.write('{"chunk": 7, "rows": [{"i"')          # the line being written when killed
    rows, info = batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=2, chunk_size=3, progress=False,
                                 result_file=str(f))
    assert info["resumed_chunks"] == 3 and info["computed_runs"] == len(ITEMS) - 9
    assert rows == expected(Toy(2.0), ITEMS)
    assert f.read_bytes() == ref.read_bytes()
    assert not journal.exists()
    # a finished file is read back, not recomputed
    rows2, info2 = batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False,
                                   result_file=str(f))
    assert rows2 == rows and info2["computed_runs"] == 0


def test_journal_of_another_study_is_refused(tmp_path):
    """Check: interface — fingerprint of the journal."""
    f = tmp_path / "study.json"
    FAIL_AT["chunk_first_item"] = 3
    try:
        with pytest.raises(RuntimeError):
            batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(f))
    finally:
        FAIL_AT["chunk_first_item"] = None
    with pytest.raises(InputError, match="different study"):
        batch.run_study(toy_chunk, Toy(2.5), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(f))
    # a finished file of another study is not overwritten silently either; --force starts over
    g = tmp_path / "done.json"
    batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(g))
    with pytest.raises(InputError, match="different study.*--force"):
        batch.run_study(toy_chunk, Toy(2.5), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(g))
    rows, info = batch.run_study(toy_chunk, Toy(2.5), ITEMS, workers=1, chunk_size=3, progress=False,
                                 result_file=str(g), force=True)
    assert rows == expected(Toy(2.5), ITEMS) and info["computed_runs"] == len(ITEMS)


def _other_code(path, what):
    """Rewrite the code version in a journal or result file as another hydrogrip version would have written it."""
    lines = path.read_text().split("\n")
    head = json.loads(lines[0])
    head["code"] = dict(head["code"], source="0" * 16) if what == "source" else None
    if what == "none":          # a file of the previous format, written before the code version was recorded
        head.pop("code")
    lines[0] = json.dumps(head)
    path.write_text("\n".join(lines))


@pytest.mark.parametrize("what", ["source", "none"])
@pytest.mark.parametrize("finished", [False, True])
def test_result_file_of_another_code_version_is_refused(tmp_path, what, finished):
    """A journal or a finished result file written by another code version (another source hash, or a file of the
    previous format without one) is not continued or reused silently: a one-line InputError naming --force;
    with force=True the study starts over and computes every run.

    Check: interface — code version in the resume fingerprint"""
    f = tmp_path / "study.json"
    if finished:
        batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(f))
        target = f
    else:
        FAIL_AT["chunk_first_item"] = 6
        try:
            with pytest.raises(RuntimeError):
                batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False,
                                result_file=str(f))
        finally:
            FAIL_AT["chunk_first_item"] = None
        target = f.with_name(f.name + ".partial")
    _other_code(target, what)
    with pytest.raises(InputError, match="another code version") as e:
        batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False, result_file=str(f))
    assert "--force" in str(e.value) and "\n" not in str(e.value)
    rows, info = batch.run_study(toy_chunk, Toy(2.0), ITEMS, workers=1, chunk_size=3, progress=False,
                                 result_file=str(f), force=True)
    assert info["resumed_chunks"] == 0 and info["computed_runs"] == len(ITEMS) and rows == expected(Toy(2.0), ITEMS)
    assert json.loads(f.read_text())["code"] == batch.code_version()


def test_code_version_follows_the_source(tmp_path, monkeypatch):
    """The code version hashes the packages' source: a copy of the package folders gives the same hash, and one
    changed byte in one module gives another.

    Check: interface — code version is a hash of the source"""
    import importlib
    import shutil

    here = batch.code_version()
    assert here["hydrogrip"] and len(here["source"]) == 16
    monkeypatch.setattr(batch, "_CODE", {})
    roots = {}
    for pkg in batch.CODE_PACKAGES:
        src = os.path.dirname(importlib.import_module(pkg).__file__)
        dst = tmp_path / pkg
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
        roots[pkg] = dst

    class Fake:
        def __init__(self, root):
            self.__file__ = str(root / "__init__.py")

    monkeypatch.setattr(importlib, "import_module", lambda name: Fake(roots[name]))
    assert batch.code_version()["source"] == here["source"]
    monkeypatch.setattr(batch, "_CODE", {})
    mod = roots["hydrogrip.controllers"] / "batch.py"
    mod.write_text(mod.read_text() + "\n# changed\n")
    assert batch.code_version()["source"] != here["source"]


def test_floats_round_trip_exactly(tmp_path):
    """The result file keeps every float bit for bit (repr), including inf and nan.

    Check: interface — file format keeps floats exactly"""
    f = tmp_path / "r.json"
    vals = [1 / 3, 1e-300, 2.5e-13, float("inf"), -0.0]
    rows, _ = batch.run_study(float_chunk, Toy(1.0), [[i, v] for i, v in enumerate(vals)], workers=1, chunk_size=2,
                              progress=False, result_file=str(f))
    _, back = batch.read_result_file(str(f))
    assert [r["v"] for r in back] == vals and math.copysign(1, back[-1]["v"]) == -1
    assert json.loads(f.read_text())["runs"] == len(vals)


def float_chunk(problem, items):
    return [{"v": v} for _, v in items]


# --- the real closed-loop study on every backend -----------------------------------------------------------
@pytest.fixture(scope="module")
def mc_study():
    from hydrogrip import montecarlo as mc

    model = mc.study_model("disturbance", object="weight-contact")
    dists = mc.parse_vary(["pump.K_leak=lognormal:nom:0.5,object.theta_c=uniform:0.74:0.84"], model)
    samples = mc.draw(dists, 6, 3, model)
    problem = mc.study_problem("disturbance", names=[d.name for d in dists], t_end=1.5, push_start=0.5,
                               push_duration=0.5, object="weight-contact")
    return mc, problem, samples


def _canon(rows):
    return json.dumps(rows, sort_keys=True)


def test_backends_identical_bit_for_bit(mc_study):
    """Serial, 2 local processes and a 2-worker Dask LocalCluster (reached by its scheduler address, as a remote
    cluster would be) give the same rows bit for bit.

    Check: consistency — three backends, the same rows"""
    distributed = pytest.importorskip("dask.distributed")
    mc, problem, samples = mc_study
    serial, _ = mc.run_study(problem, samples, workers=1, chunk_size=2, progress=False)
    procs, info = mc.run_study(problem, samples, workers=2, chunk_size=2, progress=False)
    assert info["backend"] == "processes"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cl:
        dsk, dinfo = mc.run_study(problem, samples, dask_address=cl.scheduler_address, chunk_size=2, progress=False)
    assert dinfo["backend"] == "dask" and dinfo["workers"] == 2
    own, oinfo = mc.run_study(problem, samples, dask_address="local:2", chunk_size=2, progress=False)
    assert oinfo["backend"] == "dask" and oinfo["workers"] == 2
    assert _canon(serial) == _canon(procs) == _canon(dsk) == _canon(own)
    assert all(np.isfinite(r["dip_deg"]) for r in serial if r["status"] == "ok")


def test_back_to_back_studies_on_one_client():
    """Studies of the same problem run one after another on one Client (a notebook's sweep, then its next
    sweep) each return their rows. With the problem scattered under its content hash, the studies shared one
    key and the first study's release of it could reach the scheduler after the second one's scatter: the
    second study's chunks then failed with "lost dependencies" (seen with the Monte Carlo problem).

    Source: independent — the toy rows computed here in plain Python"""
    distributed = pytest.importorskip("dask.distributed")
    problem = Toy(1.3)
    with batch.local_cluster(2) as cl, distributed.Client(cl) as client:
        for k in range(6):
            items = ITEMS[:5 + 3 * k]
            rows, info = batch.run_study(toy_chunk, problem, items, dask_address=client, chunk_size=2,
                                         progress=False)
            assert info["backend"] == "dask" and rows == expected(problem, items)


def test_local_cluster_workers_keep_glibc_default_trim():
    """hydrogrip's local cluster starts its workers with Dask's pre-spawn environment less
    MALLOC_TRIM_THRESHOLD_ (the setting that switches glibc's dynamic mmap threshold off), nothing else of it
    changed, and without the workers' statistical profiler.

    Check: interface — the workers' environment as the workers see it"""
    distributed = pytest.importorskip("dask.distributed")
    import dask

    dask_env = dask.config.get("distributed.nanny.pre-spawn-environ")
    assert "MALLOC_TRIM_THRESHOLD_" in dask_env   # what Dask does by default (else this test checks nothing)
    with batch.local_cluster(1) as cl, distributed.Client(cl) as client:
        seen = list(client.run(_worker_env, sorted(dask_env)).values())[0]
        profiling = list(client.run(_worker_profiles).values())[0]
        loop_cfg = list(client.run(_worker_config, sorted(batch.QUIET_WORKER_LOOP)).values())[0]
    assert seen["MALLOC_TRIM_THRESHOLD_"] is None
    assert dask.config.get("distributed.worker.profile.enabled") and not profiling   # on by default, off here
    assert loop_cfg == batch.QUIET_WORKER_LOOP
    assert all(dask.config.get(k) != v for k, v in batch.QUIET_WORKER_LOOP.items())   # Dask's own differ
    assert all(seen[k] == str(v) for k, v in dask_env.items() if k != "MALLOC_TRIM_THRESHOLD_")


def _worker_env(names):
    return {k: os.environ.get(k) for k in names}


def _worker_config(names):
    import dask

    return {k: dask.config.get(k) for k in names}


def _worker_profiles(dask_worker):
    return "profile" in dask_worker.periodic_callbacks


def test_real_study_killed_midway_resumes_identically(mc_study, tmp_path, monkeypatch):
    """A closed-loop Monte Carlo study killed after 2 of 3 chunks, resumed on 2 processes: the file equals the
    uninterrupted serial run's byte for byte.

    Check: interface — resume of a real study, byte for byte"""
    mc, problem, samples = mc_study
    ref = tmp_path / "ref.json"
    mc.run_study(problem, samples, workers=1, chunk_size=2, progress=False, result_file=str(ref))
    calls = {"n": 0}
    real = mc._run_weight

    def dying(*a):
        calls["n"] += 1
        if calls["n"] > 4:
            raise KeyboardInterrupt  # like a Ctrl-C during the 3rd chunk
        return real(*a)

    f = tmp_path / "runs.json"
    monkeypatch.setattr(mc, "_run_weight", dying)
    with pytest.raises(KeyboardInterrupt):
        mc.run_study(problem, samples, workers=1, chunk_size=2, progress=False, result_file=str(f))
    monkeypatch.setattr(mc, "_run_weight", real)
    assert not f.exists() and os.path.exists(str(f) + ".partial")
    rows, info = mc.run_study(problem, samples, workers=2, chunk_size=2, progress=False, result_file=str(f))
    assert info["resumed_chunks"] == 2 and info["computed_runs"] == 2
    assert f.read_bytes() == ref.read_bytes()
