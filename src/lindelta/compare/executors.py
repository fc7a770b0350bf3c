"""A thin adapter over :mod:`concurrent.futures` with the API of
``lindelta.sweep.executors`` (``make_executor``, ``run_journaled``), which
is being written on another branch. When it lands, ``compare`` and ``tune``
import it instead of this module; nothing else changes.

``make_executor(workers)``: a context manager giving an executor with
``map(fn, jobs)`` (ordered) and ``submit``; ``workers = 0`` runs in this
process, N (or None: all cores) in N spawned processes, each warmed up once
(numba's cache loaded, never written concurrently: the parent compiles
first, :func:`lindelta.simulation.warm_up`).

``run_journaled(fn, jobs, journal, executor, key, desc)``: runs the jobs
whose ``key(job)`` has no line in the JSON-lines file ``journal`` yet,
appends ``{"id": key(job), **fn(job)}`` as each finishes (flushed and
fsynced), shows a tqdm bar on stderr, and yields ``(job, record)``. Run it
again after an interruption and it runs only what is missing.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import multiprocessing
import os
import signal
from pathlib import Path


class InProcess:
    """Runs jobs in this process (workers = 0)."""

    def submit(self, fn, *args):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            fut.set_exception(exc)
        return fut

    def map(self, fn, jobs):
        return [fn(j) for j in jobs]

    workers = 1


def _worker_init():
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's
    from ..simulation import warm_up
    warm_up(("rigid-rod",))


class LocalPool:
    """N spawned worker processes."""

    def __init__(self, workers: int):
        self.workers = workers
        ctx = multiprocessing.get_context("spawn")
        self._pool = cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init)

    def submit(self, fn, *args):
        return self._pool.submit(fn, *args)

    def map(self, fn, jobs):
        return list(self._pool.map(fn, jobs))

    def shutdown(self, cancel: bool = False):
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


@contextlib.contextmanager
def make_executor(workers=None):
    """InProcess (workers = 0) or a LocalPool of ``workers`` (None: all cores)."""
    from ..simulation import warm_up
    warm_up(("rigid-rod",))                       # compile once, before any worker
    if workers == 0:
        yield InProcess()
        return
    n = workers or os.cpu_count() or 1
    pool = LocalPool(n)
    try:
        yield pool
    except BaseException:
        pool.shutdown(cancel=True)
        raise
    else:
        pool.shutdown()


def read_journal(path) -> dict:
    """id -> record of a JSON-lines journal (a torn last line is ignored)."""
    out = {}
    p = Path(path)
    if not p.exists():
        return out
    for line in p.read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if isinstance(rec, dict) and "id" in rec:
            out[rec["id"]] = rec
    return out


def run_journaled(fn, jobs, journal, executor, key, desc="runs", progress=True):
    """Run the jobs not yet in ``journal``; yield (job, record) as they finish."""
    from tqdm import tqdm

    done = read_journal(journal)
    todo = [j for j in jobs if key(j) not in done]
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=desc, unit="run",
               disable=not progress, leave=False)
    try:
        with open(journal, "a", encoding="utf-8") as fh:
            futs = {executor.submit(fn, j): j for j in todo}
            for fut in cf.as_completed(futs):
                job = futs[fut]
                try:
                    result = fut.result()
                except cf.process.BrokenProcessPool:
                    from ..errors import SimulationError
                    raise SimulationError(
                        f"a worker process died (killed, or out of memory) while running "
                        f"{key(job)!r}; the finished runs are saved in {str(journal)!r}: "
                        f"run the same command again to resume") from None
                rec = {"id": key(job), **result}
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
                bar.update(1)
                yield job, rec
    finally:
        bar.close()
