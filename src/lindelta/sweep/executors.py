"""Run many independent jobs on local processes or a Dask cluster, streamed,
resumable, with a progress bar.

Sweeps use this module, and any other analysis that runs many independent
simulations can use it as well (a controller comparison, gain tuning, a cycle
over payloads). Everything here is generic: a *job* is any picklable object,
and a *job function* ``fn(job) -> dict`` is a top-level function (or a
``functools.partial`` of one) that runs one job and returns a JSON-able dict.

The API
-------
::

    from lindelta.sweep.executors import make_executor, run_journaled

    def evaluate(job):                      # top level of an importable module
        name, overrides = job
        ...
        return {"rmse_m": 0.0012, "complete": True}

    jobs = [("r1", {"controller.kp": 800.0}), ("r2", {"controller.kp": 1500.0})]
    with make_executor(workers=4, scheduler=None) as ex:   # before claiming outputs
        for job, record in run_journaled(evaluate, jobs, "out/runs.jsonl", ex,
                                         key=lambda job: job[0], desc="compare"):
            ...                             # in completion order, already on disk

:func:`make_executor` ``(workers=None, scheduler=None, worker_timeout=60.0,
initializer=None)``
    A context manager. ``scheduler`` (a ``tcp://host:port`` address) selects
    :class:`DaskExecutor`; else ``workers`` = 0 selects :class:`InProcess`
    (runs in this process, handy for debugging and monkeypatching), and
    ``workers`` = N or None (all cores) a :class:`LocalPool` of N local
    processes: forked on Linux when the calling process has one thread (they
    start with its modules and compiled code, so compile before entering),
    else spawned. ``initializer()`` runs once in each local worker (imports,
    warm caches). Entering it connects to the cluster and waits up to
    ``worker_timeout`` seconds for a Dask worker, so do it before writing
    anything: a cluster without workers fails before any output exists.

:func:`stream` ``(fn, jobs, executor, batch_size=None, total=None,
initial=0, progress=True, desc="runs")``
    Yields ``(job, result)`` for every job, in completion order. ``jobs`` may
    be a lazy iterator; only a bounded window of batches (two per worker) is
    in flight, so memory does not grow with the number of jobs. Without a
    ``batch_size`` the batches are guided: large while much is left, small at
    the end. A tqdm bar on stderr counts ``initial`` + finished jobs of
    ``total``.

:func:`run_journaled` ``(fn, jobs, journal, executor, key, skip=None,
extra=None, **stream_args)``
    :func:`stream`, skipping the jobs whose ``key(job)`` (a str) already has a
    line in the JSON-lines file ``journal`` (or is in ``skip``, when given),
    and appending ``{"id": key(job), **extra, **result}`` for each finished
    job, flushed and fsynced per batch before it is yielded. Interrupt it at
    any point (Ctrl-C, a kill, a lost cluster) and call it again with the same
    jobs: it runs only what has no line. :class:`~lindelta.sweep.journal.Journal`
    reads such a file back.

Failure semantics
-----------------
* An exception raised by ``fn`` is a bug in the job function: it propagates
  unchanged (with the worker's traceback). Catch expected failures inside
  ``fn`` and return them as data (a sweep run that stops early is a record
  with ``"complete": false``).
* :class:`ExecutionError` (a :class:`~lindelta.errors.SimulationError`, so
  the CLI exits 1, not 2: nothing in the input was wrong) when the jobs could
  not be executed: a local worker process died (killed, out of memory), a
  Dask worker died too often running a batch (``KilledWorker``), the Dask
  scheduler went away, or no Dask worker was available for
  ``worker_timeout`` seconds. Finished jobs are on disk; rerun to resume.
* :class:`~lindelta.errors.LindeltaError` (exit 2) for a scheduler address
  lindelta cannot use (``tls://``, ``ucx://``: only ``tcp://``), for a
  scheduler it cannot connect to, and when Dask is not installed (``pip
  install "lindelta[cluster]"``).
* Ctrl-C: local workers ignore SIGINT (no tracebacks from idle workers); the
  parent terminates them and raises KeyboardInterrupt (the CLI exits 130).

Local workers die with their parent: on Linux through a parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGTERM)``), elsewhere by polling the parent's pid
twice a second; a worker whose parent is gone exits at once.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import json
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from pathlib import Path

from ..errors import LindeltaError, SimulationError

__all__ = ["ExecutionError", "InProcess", "LocalPool", "DaskExecutor", "make_executor",
           "stream", "stream_batches", "run_journaled", "DEFAULT_WORKER_TIMEOUT"]

#: Seconds to wait for a Dask worker (at start, and whenever none is left).
DEFAULT_WORKER_TIMEOUT = 60.0
_CLUSTER_HINT = 'pip install "lindelta[cluster]"'


class ExecutionError(SimulationError):
    """The jobs could not be executed (a worker died, the cluster went away).

    Not bad input: the CLI exits 1. Finished jobs are saved; run again to
    resume."""


# --------------------------------------------------------------------------- #
# worker side
def _run_batch(fn, batch) -> list:
    """Run one batch in a worker: the list of ``fn(job)``."""
    return [fn(job) for job in batch]


def _die_with_parent(parent_pid: int) -> None:
    """Make this (worker) process exit when ``parent_pid`` exits."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0:
                if os.getppid() != parent_pid:  # the parent died before prctl
                    os._exit(1)
                return
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass

    def watch():  # pragma: no cover - non-Linux
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="lindelta-parent-watch", daemon=True).start()


def _worker_start(parent_pid: int, initializer) -> None:
    """Initializer of every local worker process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    _die_with_parent(parent_pid)
    if initializer is not None:
        initializer()


# --------------------------------------------------------------------------- #
class InProcess:
    """Run the batches in this process, one after another (``workers=0``)."""

    n_slots = 1
    name = "this process"

    def __init__(self, initializer=None):
        self.initializer = initializer

    def __enter__(self):
        if self.initializer is not None:
            self.initializer()
        return self

    def __exit__(self, *exc):
        return False

    def map_batches(self, fn, batches):
        for b in batches:
            yield b, _run_batch(fn, b)


def _exit_text(code) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class LocalPool:
    """Batches on a pool of ``workers`` local processes, a bounded number in
    flight (two per worker). ``start_method``: ``"fork"`` or ``"spawn"``
    (default: fork on Linux while this process has one thread, else spawn);
    forked workers are started on entering the pool."""

    name = "local worker processes"

    def __init__(self, workers: int, initializer=None, start_method: str | None = None):
        self.n_slots = int(workers)
        self.initializer = initializer
        self.start_method = start_method
        self._ex = None
        self._procs = {}  # pid -> Process, every worker started (the pool forgets dead ones)

    def _method(self) -> str:
        """``fork`` on Linux while this process has one thread (workers then
        start at once, with every module and compiled kernel of the parent:
        warm the kernels up before entering), else ``spawn``."""
        if self.start_method is not None:
            return self.start_method
        if sys.platform.startswith("linux") and threading.active_count() == 1:
            return "fork"
        return "spawn"

    def __enter__(self):
        method = self._method()
        ctx = multiprocessing.get_context(method)
        self._ex = cf.ProcessPoolExecutor(max_workers=self.n_slots, mp_context=ctx,
                                          initializer=_worker_start,
                                          initargs=(os.getpid(), self.initializer))
        if method == "fork":
            # fork every worker now, while this process has one thread (the
            # pool's own thread and a progress bar's come later), and with
            # nothing buffered that a child would write out again
            # (the pool forks them all on its first submit; a worker that dies
            # starting up breaks the pool, and the first batch then says so)
            sys.stdout.flush()
            sys.stderr.flush()
            self._submit(_run_batch, [])
        return self

    def _terminate(self) -> None:
        for p in list(getattr(self._ex, "_processes", {}).values()):
            try:
                p.terminate()
            except (OSError, AttributeError):  # pragma: no cover
                pass

    def __exit__(self, et, ev, tb):
        if et is not None:  # interrupted or failed: do not wait for running batches
            self._terminate()
        self._ex.shutdown(wait=True, cancel_futures=True)
        return False

    def _died(self) -> str:
        """Which worker died, and how (the pool terminates the others with SIGTERM)."""
        # the pool fails the futures before its own thread joins the workers, and
        # two threads reaping one child race (the loser sees ECHILD and no exit
        # code), so read the exit codes until they are known, for a few seconds
        deadline = time.monotonic() + 5.0
        while True:
            for p in self._procs.values():
                with contextlib.suppress(Exception):
                    p.join(timeout=0.2)
            codes = {pid: p.exitcode for pid, p in self._procs.items()}
            if all(c is not None for c in codes.values()) or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        dead = [(pid, c) for pid, c in codes.items() if c is not None]
        first = [d for d in dead if d[1] != -signal.SIGTERM] or dead
        if not first:
            return "a worker process died"
        return "worker process " + ", ".join(f"pid {pid} ({_exit_text(c)})"
                                             for pid, c in first) + " died"

    def _submit(self, fn, b):
        # spawned children inherit SIG_IGN: a Ctrl-C while a worker starts up
        # cannot make it print a traceback before its initializer runs. Only
        # while the pool may still start a worker (it starts them on submit,
        # up to n_slots): afterwards a Ctrl-C here must reach the parent
        started = len(getattr(self._ex, "_processes", None) or {})
        main = (threading.current_thread() is threading.main_thread()
                and started < self.n_slots)
        old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            return self._ex.submit(_run_batch, fn, b)
        finally:
            if main:
                signal.signal(signal.SIGINT, old)
            self._procs.update(getattr(self._ex, "_processes", None) or {})

    def map_batches(self, fn, batches):
        pending = {}
        for b in itertools.islice(batches, 2 * self.n_slots):
            pending[self._submit(fn, b)] = b
        while pending:
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for f in finished:
                b = pending.pop(f)
                try:
                    res = f.result()
                except cf.process.BrokenProcessPool:
                    raise ExecutionError(
                        f"{self._died()} (killed, out of memory, or a script that starts the "
                        f"runs at import time: workers are spawned and import the main module, "
                        f"so call it under 'if __name__ == \"__main__\":'); the finished runs "
                        f"are saved: run the same command again to resume") from None
                yield b, res
            for b in itertools.islice(batches, len(finished)):
                pending[self._submit(fn, b)] = b


class _ReconnectNoise(logging.Filter):
    """Drops what ``distributed.client`` logs after it lost its scheduler:
    the traceback of its reconnect task, cancelled when the client is closed
    (a record whose exc_info is CancelledError), and its "Failed to reconnect
    to scheduler" line. lindelta reports the lost scheduler itself, in one
    line (:meth:`DaskExecutor._lost`); every other record passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        import asyncio  # loaded already wherever distributed logs

        exc = record.exc_info[0] if record.exc_info else None
        if exc is not None and issubclass(exc, asyncio.CancelledError):
            return False
        return not str(record.msg).startswith("Failed to reconnect to scheduler")


_RECONNECT_NOISE = _ReconnectNoise()


class DaskExecutor:
    """Batches on a Dask distributed cluster, gathered as they complete.

    Parameters
    ----------
    address : str
        ``tcp://host:port`` or ``host:port`` of the scheduler.
    worker_timeout : float
        Seconds to wait for at least one worker, at start and whenever every
        worker has left (default :data:`DEFAULT_WORKER_TIMEOUT`).
    connect_timeout : float
        Seconds to connect to the scheduler, and to keep trying to reconnect
        after losing it.
    """

    name = "the Dask cluster"

    def __init__(self, address: str, worker_timeout: float = DEFAULT_WORKER_TIMEOUT,
                 connect_timeout: float = 10.0):
        if not isinstance(address, str) or not address.strip():
            raise LindeltaError(f"--scheduler must be an address such as tcp://host:8786, got "
                                f"{address!r}")
        scheme = address.split("://", 1)[0].lower() if "://" in address else "tcp"
        if scheme != "tcp":
            why = {"tls": "tls:// needs certificates, which lindelta does not take",
                   "ucx": "ucx:// needs the UCX transport (ucx-py), which lindelta does not "
                          "install",
                   "inproc": "inproc:// is an address inside another Python process"}
            raise LindeltaError(
                f"--scheduler {address!r}: lindelta connects to a Dask scheduler over tcp:// "
                f"only ({why.get(scheme, f'{scheme}:// is not a transport lindelta uses')}); "
                f"give tcp://HOST:PORT, e.g. through an SSH tunnel to a TLS cluster")
        wt = float(worker_timeout)
        if not (math.isfinite(wt) and wt > 0):
            raise LindeltaError(f"worker timeout must be a positive number of seconds, got "
                                f"{worker_timeout!r}")
        self.address = address
        self.worker_timeout = wt
        self.connect_timeout = float(connect_timeout)
        self.client = None
        self.n_slots = 1

    def __enter__(self):
        try:
            from dask.distributed import Client
        except ImportError:
            raise LindeltaError(f"--scheduler needs Dask, which is not installed: "
                                f"{_CLUSTER_HINT}") from None
        log = logging.getLogger("distributed.client")
        if _RECONNECT_NOISE not in log.filters:
            log.addFilter(_RECONNECT_NOISE)
        try:
            self.client = Client(self.address, timeout=f"{self.connect_timeout:g}s")
        except Exception as exc:  # OSError, TimeoutError, ValueError, TypeError ...
            raise LindeltaError(f"cannot connect to the Dask scheduler at {self.address!r}: "
                                f"{type(exc).__name__}: {' '.join(str(exc).split())}") from None
        try:
            self._wait_for_workers("nothing was run")
            self.n_slots = max(1, sum(self.client.nthreads().values()))
        except BaseException:
            self._close()
            raise
        return self

    def _wait_for_workers(self, what: str) -> None:
        try:
            self.client.wait_for_workers(1, timeout=self.worker_timeout)
        except TimeoutError:
            raise ExecutionError(
                f"no Dask worker joined the scheduler at {self.address} within "
                f"{self.worker_timeout:g} s (the worker timeout, --worker-timeout); {what}. "
                f"Start workers (dask worker {self.address} --nthreads 1) and run the same "
                f"command again to resume") from None
        except Exception as exc:
            raise self._lost(exc) from None

    def _lost(self, exc) -> ExecutionError:
        return ExecutionError(
            f"lost the Dask scheduler at {self.address} ({type(exc).__name__}: "
            f"{' '.join(str(exc).split()) or 'connection closed'}); the finished runs are saved: "
            f"restart the cluster and run the same command again to resume")

    def _close(self) -> None:
        if self.client is not None:
            try:
                self.client.close(timeout=5)
            except Exception:  # the scheduler may be gone already
                pass
            self.client = None

    def __exit__(self, *exc):
        self._close()
        return False

    def _n_workers(self) -> int:
        return len(self.client.nthreads())

    def map_batches(self, fn, batches):
        from dask.distributed import wait
        from distributed import KilledWorker

        pending = {}

        def submit(b):
            pending[self.client.submit(_run_batch, fn, b, pure=False)] = b

        try:
            for b in itertools.islice(batches, 2 * self.n_slots):
                submit(b)
            no_worker_since = None
            while pending:
                try:
                    done = wait(list(pending), timeout=1.0, return_when="FIRST_COMPLETED").done
                except TimeoutError:
                    done = set()
                except (cf.CancelledError, OSError) as exc:  # the scheduler went away
                    raise self._lost(exc) from None
                if not done:
                    if self.client.status not in ("running", "connecting"):
                        raise self._lost(ConnectionError(f"client {self.client.status}"))
                    try:
                        n = self._n_workers()
                    except Exception as exc:
                        raise self._lost(exc) from None
                    if n:
                        no_worker_since = None
                    elif no_worker_since is None:
                        no_worker_since = time.monotonic()
                    elif time.monotonic() - no_worker_since > self.worker_timeout:
                        raise ExecutionError(
                            f"every Dask worker left the scheduler at {self.address} and none "
                            f"came back within {self.worker_timeout:g} s (the worker timeout); "
                            f"the finished runs are saved: start workers and run the same "
                            f"command again to resume")
                    continue
                for f in done:
                    b = pending.pop(f)
                    try:
                        res = f.result()
                    except KilledWorker as exc:
                        raise ExecutionError(
                            f"a Dask worker died running a batch of {len(b)} runs, as often as "
                            f"the scheduler allows (KilledWorker: {' '.join(str(exc).split())}); "
                            f"the finished runs are saved: run the same command again to resume "
                            f"(if it happens again, a run may exhaust the workers' memory)") \
                            from None
                    except (cf.CancelledError, OSError) as exc:
                        raise self._lost(exc) from None
                    f.release()
                    yield b, res
                    for nb in itertools.islice(batches, 1):
                        submit(nb)
        finally:
            for f in pending:
                try:
                    f.cancel()
                except Exception:  # pragma: no cover - the scheduler may be gone
                    pass


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  worker_timeout: float = DEFAULT_WORKER_TIMEOUT, initializer=None):
    """The executor for these settings (see the module docstring)."""
    if scheduler:
        return DaskExecutor(scheduler, worker_timeout=worker_timeout)
    n = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        from ..errors import ParameterError

        raise ParameterError(f"workers must be an integer >= 0, got {workers!r}",
                             keys=("workers",))
    return InProcess(initializer) if n == 0 else LocalPool(n, initializer)


# --------------------------------------------------------------------------- #
def _auto_batch(n_left: int, slots: int) -> int:
    """Jobs in the next batch: about a quarter of each slot's share of what is
    left, between 1 and 32."""
    return int(min(32, max(1, math.ceil(n_left / (4 * max(1, slots))))))


class _NoBar:
    """The progress bar of ``progress=False``."""

    def update(self, n) -> None:
        pass

    def close(self) -> None:
        pass


def stream_batches(fn, jobs, executor, batch_size: int | None = None,
                   total: int | None = None, initial: int = 0, progress: bool = True,
                   desc: str = "runs"):
    """Yield ``(batch, results)``, two lists, per finished batch (the
    arguments of :func:`stream`)."""
    it = iter(jobs)
    left = [None if total is None else max(0, total - initial)]

    def batches():
        while True:
            if batch_size:
                size = batch_size
            elif left[0] is None:
                size = 1
            else:
                size = _auto_batch(left[0], executor.n_slots)
            b = list(itertools.islice(it, size))
            if not b:
                return
            if left[0] is not None:
                left[0] -= len(b)
            yield b

    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=initial, file=sys.stderr, unit="run", desc=desc,
                   dynamic_ncols=True, leave=True)
    else:  # no tqdm at all: even a disabled bar leaves its monitor thread running, and
        bar = _NoBar()  # a process with two threads spawns its next pool's workers
    from .. import plugins

    try:  # the workers load this process's plug-ins before the first job
        for b, results in executor.map_batches(plugins.carry(fn),
                                               map(plugins.carry_jobs, batches())):
            yield b, results
            bar.update(len(b))
    finally:
        bar.close()


def stream(fn, jobs, executor, batch_size: int | None = None, total: int | None = None,
           initial: int = 0, progress: bool = True, desc: str = "runs"):
    """Yield ``(job, result)`` for every job, in completion order (see the
    module docstring). ``total`` is the bar's total (default: unknown);
    without ``batch_size``, batches are guided by ``total - initial``."""
    for b, results in stream_batches(fn, jobs, executor, batch_size=batch_size, total=total,
                                     initial=initial, progress=progress, desc=desc):
        yield from zip(b, results)


class _Appender:
    """Append JSON lines to a file, flushed and fsynced per call."""

    def __init__(self, path):
        self.fh = open(path, "ab")

    def write(self, records) -> None:
        self.fh.write(b"".join(json.dumps(r, allow_nan=False).encode() + b"\n" for r in records))
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def run_journaled(fn, jobs, journal, executor, key, skip=None, extra=None, **stream_args):
    """:func:`stream` with a journal: skip finished jobs, append each result
    (see the module docstring). Yields ``(job, record)``, the record as
    written (one write and fsync per batch, before its records are yielded)."""
    from .journal import Journal

    journal = Path(journal)
    if skip is None:
        skip = set(Journal(journal).scan(repair=True))
    todo = (j for j in jobs if key(j) not in skip)
    extra = dict(extra or {})
    out = _Appender(journal)
    try:
        for b, results in stream_batches(fn, todo, executor, **stream_args):
            recs = [{"id": key(job), **extra, **res} for job, res in zip(b, results)]
            out.write(recs)
            yield from zip(b, recs)
    finally:
        out.close()
