"""One batch engine for many independent runs: gain sweeps and Monte Carlo studies.

A *study* is a picklable ``problem`` (what every run shares), a list of picklable ``items`` (one per run)
and a module-level function ``fn(problem, items) -> rows`` that computes one **chunk** of items and
returns one dict of plain scalars per item. :func:`run_study` cuts the items into fixed chunks and runs
them

* ``serial``     — in this process;
* ``processes``  — on a local process pool (``fork`` where it exists: the workers inherit whatever the
  parent built in ``prepare``, e.g. the plant and its compiled closed loop);
* ``dask``       — on a Dask cluster: a ``distributed.Client``/``LocalCluster``, a scheduler address
  (``tcp://host:8786``), or ``"local"`` / ``"local:N"`` for a local cluster of N workers that the study
  starts and stops itself (:func:`local_cluster`); the problem is scattered to the workers once.

**Dask worker settings.** :func:`local_cluster` changes three of Dask's defaults for its workers:

* no ``MALLOC_TRIM_THRESHOLD_=65536`` (the nanny's ``distributed.nanny.pre-spawn-environ``): setting any trim
  threshold switches glibc's dynamic mmap threshold off, so every block above 128 KiB (a run's logs, the
  closed loop's buffers) is mapped, faulted in and unmapped on each allocation;
* no statistical profiler (every 10 ms it takes the GIL to walk the computing thread's stack, for the
  dashboard's profile page);
* rarer event-loop housekeeping (:data:`QUIET_WORKER_LOOP`: tick, memory check and system statistics every 1,
  1 and 10 s instead of 20 ms, 100 ms and 500 ms; each wake takes the GIL from the computing thread).

What each setting is worth: ``benchmarks/results/dask_worker_settings.md`` (benchmarks/README.md,
"Timing notes"). A cluster you start yourself gets the same with
``dask.config.set({"distributed.nanny.pre-spawn-environ": batch.worker_environ(),
"distributed.worker.profile.enabled": False, **batch.QUIET_WORKER_LOOP})`` around its creation; on a remote
cluster, leave ``MALLOC_TRIM_THRESHOLD_`` unset in the workers' environment and set the other options in
their Dask configuration. Results are the same bit for bit either way.

**Identical results.** The chunks depend only on the number of items and ``chunk_size`` (never on the
backend or the worker count), every item is computed by the same code whatever chunk it is in, and the
rows are put back in item order — so the three backends give the same rows bit for bit
(``tests/test_batch.py``).

**Resumable result file.** With ``result_file``, every finished chunk is appended (one JSON line, floats
written by ``repr`` so they read back exactly) to a journal ``<result_file>.partial`` whose first line is
the study's fingerprint (a SHA-256 of the function, the problem, the items and the chunk size) and the
**code version** (:func:`code_version`: hydrogrip's version, a SHA-256 of its source files, the CasADi and
NumPy versions). A study that is killed leaves the journal; running the same study again with the same
code reads the finished chunks and computes only the rest. A journal or a finished file of a different
study, or written by another code version, is refused with a one-line error (its rows would be mixed
with, or stand in for, rows this code computes), unless ``force=True`` (``--force``), which deletes it and
starts over. When every chunk is in, the result file is written atomically (header + rows in item order)
and the journal removed, so a resumed study's file is byte-for-byte the file of an uninterrupted run.

Progress: a ``tqdm`` bar over runs on stderr (``progress=False`` to silence; no bar without tqdm,
the optional ``progress`` extra).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time

from hydrogrip.dynamics.errors import InputError

__all__ = ["FORMAT", "BACKENDS", "default_chunk_size", "make_chunks", "fingerprint", "CODE_PACKAGES",
           "code_version", "read_result_file", "LOCAL_PREFIX", "worker_environ", "QUIET_WORKER_LOOP",
           "local_cluster", "parse_local_address", "require_dask", "run_study"]

FORMAT = "hydrogrip-batch/2"   # /2: the header carries the code version
BACKENDS = ("serial", "processes", "dask")


def default_chunk_size(n_items: int) -> int:
    """Items per chunk when none is given: about 32 chunks (load balance on a few workers, resume
    granularity), at least 1 and at most 200 items per chunk. Depends on ``n_items`` only."""
    return int(min(200, max(1, math.ceil(n_items / 32))))


def make_chunks(items: list, chunk_size: int) -> list[list]:
    """Consecutive chunks of ``chunk_size`` items (the last one shorter)."""
    return [items[i:i + chunk_size] for i in range(0, len(items), chunk_size)]


def fingerprint(fn, problem, items, chunk_size: int) -> str:
    """SHA-256 of what determines the study's rows: the chunk function's qualified name, ``repr`` of the
    problem (dataclasses print every field), the items as JSON, and the chunk size."""
    h = hashlib.sha256()
    for part in (f"{fn.__module__}.{fn.__qualname__}", repr(problem), json.dumps(items, sort_keys=True),
                 str(int(chunk_size))):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


#: the packages whose source decides a run's rows (folders of hydrogrip, hydrogrip.dynamics, hydrogrip.controllers)
CODE_PACKAGES = ("hydrogrip", "hydrogrip.dynamics", "hydrogrip.controllers")
_CODE: dict = {}


def code_version() -> dict:
    """The version of the code that computes the rows: ``hydrogrip`` (the package version), ``source``
    (SHA-256 of every ``.py``/``.c``/``.h`` file under the folders of :data:`CODE_PACKAGES`, by relative path
    and content — so an edit that does not bump the version still counts), ``casadi`` and ``numpy``
    (their arithmetic is in every row). Computed once per process."""
    if _CODE:
        return dict(_CODE)
    import importlib
    from importlib import metadata

    import casadi
    import numpy

    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        root = os.path.dirname(importlib.import_module(pkg).__file__)
        files = []
        for folder, dirs, names in os.walk(root):
            dirs[:] = sorted(d for d in dirs if not d.startswith((".", "__pycache__")))
            files += [os.path.join(folder, n) for n in names if n.endswith((".py", ".c", ".h"))]
        for path in sorted(files):
            h.update(f"{pkg}/{os.path.relpath(path, root)}".encode() + b"\0")
            with open(path, "rb") as f:
                h.update(f.read())
            h.update(b"\0")
    try:
        version = metadata.version("hydrogrip")
    except metadata.PackageNotFoundError:
        version = "unknown"
    _CODE.update(hydrogrip=version, source=h.hexdigest()[:16], casadi=casadi.__version__, numpy=numpy.__version__)
    return dict(_CODE)


def _code_text(code) -> str:
    if not isinstance(code, dict):
        return "an older hydrogrip (no code version recorded)"
    return ", ".join(f"{k} {code.get(k)}" for k in ("hydrogrip", "source", "casadi", "numpy"))


def _check_header(path: str, head, header: dict) -> None:
    """One-line refusal when a result file or journal is not this study computed by this code."""
    if not isinstance(head, dict) or head.get("fingerprint") != header["fingerprint"]:
        raise InputError(f"result file '{path}' belongs to a different study (other problem, runs or chunk size); "
                         "use --force to start over, delete it, or choose another --out")
    if head.get("code") != header["code"]:
        raise InputError(f"result file '{path}' was written by another code version ({_code_text(head.get('code'))}; "
                         f"this is {_code_text(header['code'])}): its rows cannot be continued; use --force to "
                         "start over, or delete it")


def _plain(v):
    """Row values as JSON scalars (numpy scalars to Python; floats kept exactly)."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, bool):
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return v
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    raise TypeError(f"batch rows hold plain scalars; got {type(v).__name__}")


def _clean_rows(rows, n_expected: int, k: int) -> list[dict]:
    rows = list(rows)
    if len(rows) != n_expected:
        raise RuntimeError(f"batch: chunk {k} returned {len(rows)} rows for {n_expected} items")
    return [{key: _plain(v) for key, v in r.items()} for r in rows]


class _Journal:
    """The append-only journal ``<path>.partial``: header line, then one line per finished chunk."""

    def __init__(self, path: str, header: dict):
        self.path, self.partial, self.header = path, path + ".partial", header
        self.done: dict[int, list] = {}
        self._fh = None

    def load(self) -> dict[int, list]:
        if not os.path.exists(self.partial):
            return {}
        with open(self.partial, encoding="utf-8") as f:
            lines = f.read().split("\n")
        try:
            head = json.loads(lines[0])
        except (ValueError, IndexError):
            head = None
        _check_header(self.partial, head, self.header)
        for ln in lines[1:]:
            if not ln.strip():
                continue
            try:
                rec = json.loads(ln)
            except ValueError:
                break  # the line being written when the study was killed
            self.done[int(rec["chunk"])] = rec["rows"]
        return self.done

    def open(self):
        fresh = not os.path.exists(self.partial)
        if not fresh:
            # rewrite the valid part (drops a torn last line) before appending
            tmp = self.partial + ".tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(json.dumps(self.header) + "\n")
                for k in sorted(self.done):
                    f.write(json.dumps({"chunk": k, "rows": self.done[k]}) + "\n")
            os.replace(tmp, self.partial)
        self._fh = open(self.partial, "a", encoding="utf-8")
        if fresh:
            self._fh.write(json.dumps(self.header) + "\n")
            self._fh.flush()

    def append(self, k: int, rows: list):
        self.done[k] = rows
        self._fh.write(json.dumps({"chunk": k, "rows": rows}) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def finish(self, rows: list):
        from hydrogrip.dynamics.simulate import write_atomic

        self.close()
        write_atomic(self.path, lambda f: f.write(json.dumps(dict(self.header, rows=rows)) + "\n"))
        os.remove(self.partial)


def read_result_file(path: str) -> tuple[dict, list[dict]]:
    """``(header, rows)`` of a finished result file."""
    with open(path, encoding="utf-8") as f:
        d = json.load(f)
    rows = d.pop("rows")
    return d, rows


#: what ``dask_address="local[:N]"`` asks for: a local cluster started (and stopped) by the study
LOCAL_PREFIX = "local"


def worker_environ() -> dict:
    """Dask's configured pre-spawn environment of its workers less ``MALLOC_TRIM_THRESHOLD_`` (see the
    module docstring): the environment :func:`local_cluster` starts its workers with."""
    require_dask()
    import dask

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    return env


#: the workers' event-loop housekeeping, made rarer: Dask's defaults (a tick every 20 ms, a memory check every
#: 100 ms, system statistics every 500 ms) each take the GIL from the computing thread
#: (benchmarks/dask_worker_settings.py)
QUIET_WORKER_LOOP = {"distributed.admin.tick.interval": "1000ms",
                     "distributed.worker.memory.monitor-interval": "1000ms",
                     "distributed.admin.system-monitor.interval": "10000ms"}


def local_cluster(n_workers: int = 2, profile: bool = False, **kwargs):
    """A ``distributed.LocalCluster`` for hydrogrip's studies: ``n_workers`` worker processes with one thread
    each (the runs hold the GIL in CasADi's Python calls, so threads would share one core), no dashboard
    unless asked, workers started with :func:`worker_environ`, and — unless ``profile`` — without the
    workers' statistical profiler (every 10 ms it takes the GIL from the computing thread to walk its stack;
    it feeds only the dashboard's profile page), and with the event loop's housekeeping made rarer
    (:data:`QUIET_WORKER_LOOP`: memory limits are checked every second instead of every 0.1 s). Close it
    (or use it as a context manager) when done; ``kwargs`` go to ``LocalCluster``."""
    dd = require_dask()
    if not isinstance(n_workers, int) or n_workers < 1:
        raise InputError(f"Dask workers = {n_workers!r} must be a whole number >= 1")
    opts = dict(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None)
    opts.update(kwargs)
    import dask

    # A nanny also writes its pre-spawn environment into this process's os.environ before spawning (Dask's
    # nanny docs: "poisoning the process running the Nanny"), so after any earlier cluster in this process
    # the variable would reach the workers through inheritance: keep it out while this cluster spawns.
    saved = os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": worker_environ(),
                              "distributed.worker.profile.enabled": bool(profile), **QUIET_WORKER_LOOP}):
            return dd.LocalCluster(**opts)
    finally:
        if saved is not None:
            os.environ["MALLOC_TRIM_THRESHOLD_"] = saved


def parse_local_address(address) -> int | None:
    """The worker count of ``"local"`` (every core) or ``"local:N"``; None for any other address. A malformed
    ``local:…`` is a one-line InputError."""
    if not isinstance(address, str) or not (address == LOCAL_PREFIX or address.startswith(LOCAL_PREFIX + ":")):
        return None
    if address == LOCAL_PREFIX:
        return os.cpu_count() or 1
    text = address[len(LOCAL_PREFIX) + 1:]
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1 or n > 1024:
        raise InputError(f"Dask address '{address}': the worker count after 'local:' must be a whole number "
                         f"in [1, 1024]")
    return n


def require_dask(feature: str = "a study on a Dask cluster"):
    """``dask.distributed``, or a one-line InputError naming the extra that installs it (checked before any
    work starts)."""
    from hydrogrip.dynamics.errors import optional_import

    return optional_import("dask.distributed", feature)


class _NoBar:
    def update(self, n=1):
        pass

    def close(self):
        pass


def _bar(total: int, label: str, enabled: bool, stream, initial: int):
    """A tqdm bar over runs (tqdm is the optional ``progress`` extra: without it, no bar)."""
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, initial=initial, desc=label, unit="run", disable=not enabled,
                file=stream or sys.stderr, dynamic_ncols=True, leave=True)


def run_study(fn, problem, items: list, *, workers: int | None = None, dask_address=None,
              chunk_size: int | None = None, progress: bool = True, result_file: str | None = None,
              label: str = "runs", stream=None, prepare=None, force: bool = False) -> tuple[list[dict], dict]:
    """Run ``fn(problem, chunk)`` over the chunks of ``items``; rows in item order.

    Parameters
    ----------
    fn : callable
        Module-level (picklable) ``fn(problem, items) -> list of dicts`` (one per item, plain scalars).
    problem : picklable
        Shared by every run; its ``repr`` enters the fingerprint (use a dataclass).
    items : list
        JSON-serialisable per-run specifications.
    workers : int, optional
        Local worker processes (default: every core); 1 runs serially in this process.
    dask_address : str, distributed.Client or LocalCluster, optional
        Run on Dask instead of local processes: a client, a cluster, a scheduler address, or ``"local"`` /
        ``"local:N"`` (a :func:`local_cluster` of every core / N workers, started and stopped by this call;
        its start-up, about 1 s, is in ``wall_s``).
    chunk_size : int, optional
        Items per chunk (default :func:`default_chunk_size`); fixes the chunks for every backend.
    result_file : str, optional
        Resumable result file (see the module docstring).
    prepare : callable, optional
        ``prepare(problem)`` run in this process before the pool forks (warm caches).
    force : bool
        Delete a result file or journal of another study or code version and start over (default: refuse).

    Returns
    -------
    rows, info
        ``info``: ``backend``, ``workers``, ``chunks``, ``chunk_size``, ``runs``, ``resumed_chunks``,
        ``computed_runs``, ``wall_s`` (this call), ``fingerprint``.
    """
    items = list(items)
    if not items:
        raise InputError("the study has no runs")
    if dask_address is not None:
        require_dask()
        parse_local_address(dask_address)   # a malformed local:N fails before any work
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers = {workers!r} must be a whole number >= 1")
    cs = default_chunk_size(len(items)) if chunk_size is None else chunk_size
    if not isinstance(cs, int) or cs < 1:
        raise InputError(f"chunk size = {cs!r} runs must be a whole number >= 1")
    chunks = make_chunks(items, cs)
    fp = fingerprint(fn, problem, items, cs)
    header = {"format": FORMAT, "label": label, "fingerprint": fp, "code": code_version(), "runs": len(items),
              "chunk_size": cs, "chunks": len(chunks)}
    t0 = time.perf_counter()
    results: dict[int, list] = {}
    journal = None
    if result_file is not None:
        if force:
            for path in (result_file, result_file + ".partial"):
                if os.path.exists(path):
                    os.remove(path)
        if os.path.exists(result_file) and not os.path.exists(result_file + ".partial"):
            try:
                head, rows = read_result_file(result_file)
            except (ValueError, KeyError, AttributeError, TypeError):
                head, rows = None, None
            _check_header(result_file, head, header)   # already complete: this study, this code
            return rows, dict(backend="none", workers=0, chunks=len(chunks), chunk_size=cs, runs=len(items),
                              resumed_chunks=len(chunks), computed_runs=0, wall_s=time.perf_counter() - t0,
                              fingerprint=fp)
        journal = _Journal(result_file, header)
        results.update(journal.load())
        journal.open()
    resumed = len(results)
    todo = [k for k in range(len(chunks)) if k not in results]
    bar = _bar(len(items), label, progress, stream, sum(len(chunks[k]) for k in results))

    def record(k, rows):
        rows = _clean_rows(rows, len(chunks[k]), k)
        results[k] = rows
        if journal is not None:
            journal.append(k, rows)
        bar.update(len(chunks[k]))

    try:
        if dask_address is not None:
            backend, n_workers = "dask", _run_dask(fn, problem, chunks, todo, dask_address, record)
        else:
            n_workers = workers or os.cpu_count() or 1
            if prepare is not None and todo:
                prepare(problem)
            if n_workers <= 1 or len(todo) <= 1:
                backend, n_workers = "serial", 1
                for k in todo:
                    record(k, fn(problem, chunks[k]))
            else:
                backend = "processes"
                n_workers = min(n_workers, len(todo))
                _run_processes(fn, problem, chunks, todo, n_workers, record)
    finally:
        bar.close()
        if journal is not None:
            journal.close()
    rows = [r for k in range(len(chunks)) for r in results[k]]
    if journal is not None:
        journal.finish(rows)
    info = dict(backend=backend, workers=n_workers, chunks=len(chunks), chunk_size=cs, runs=len(items),
                resumed_chunks=resumed, computed_runs=sum(len(chunks[k]) for k in todo),
                wall_s=time.perf_counter() - t0, fingerprint=fp)
    return rows, info


#: the chunk function and problem of the study a pool worker serves (set once per worker by _init_worker)
_WORKER: dict = {}


def _init_worker(fn, problem):
    """Pool initializer: keep the study's function and problem in the worker (handed over once, at the
    worker's start — inherited with fork — instead of pickled with every chunk)."""
    _WORKER["fn"], _WORKER["problem"] = fn, problem


def _worker_chunk(chunk):
    return _WORKER["fn"](_WORKER["problem"], chunk)


def _run_processes(fn, problem, chunks, todo, n_workers, record):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    ex = ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(fn, problem))
    try:
        futs = {ex.submit(_worker_chunk, chunks[k]): k for k in todo}
        for fut in as_completed(futs):
            record(futs[fut], fut.result())
    except BaseException:
        ex.shutdown(wait=True, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _run_dask(fn, problem, chunks, todo, address, record) -> int:
    dd = require_dask()
    Client, as_completed = dd.Client, dd.as_completed

    own = not isinstance(address, Client)
    n_local = parse_local_address(address)
    cluster = local_cluster(n_local) if n_local is not None else None
    try:
        client = Client(cluster if cluster is not None else address) if own else address
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        if todo:
            # a key of its own (hash=False): under a content-hash key, a study that follows another of the same
            # problem on the same client shares the key, and the first study's release of it can reach the
            # scheduler after the second one's scatter — its chunks then fail with "lost dependencies"
            pf = client.scatter(problem, broadcast=True, hash=False)
            futs = [client.submit(fn, pf, chunks[k], pure=False, key=f"hydrogrip-chunk-{k}-{time.time_ns()}")
                    for k in todo]
            index = {f.key: k for f, k in zip(futs, todo)}
            try:
                for fut in as_completed(futs):
                    record(index[fut.key], fut.result())
            except BaseException:
                client.cancel(futs)
                raise
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
    return n_workers
