"""The 1,000-run sweep and the executors' per-job overhead, this tree against
an earlier commit, side by side in one run (medians over repeats).

    python benchmarks/sweep_side_by_side.py [--baseline COMMIT] [--new COMMIT]
                                            [--repeats 3] [--workers 2] [--runs 1000]

The baseline is ``git archive COMMIT src`` unpacked into a temporary
directory and put first on PYTHONPATH, so both trees run with the same
interpreter and libraries. Runs alternate (new, old, new, old, ...) so that a
machine whose load changes during the benchmark affects both alike.

Printed: the wall time of the whole sweep (process start, imports, worker
start-up and the summaries included) and the parent's peak RSS; and, for
this tree only, the executors' overhead: 2,000 trivial jobs through
``run_journaled`` on the local pool (jobs/s), which bounds what the
generic API costs an analysis beyond its own simulations.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from run import _sized_sweep  # noqa: E402  (the same 1,000-run grid as run.py)


def _sweep(spec_path, out_dir, workers, pythonpath=None) -> dict:
    code = (
        "import json, resource, time\n"
        "t0 = time.perf_counter()\n"
        "from lindelta.sweep import run_sweep\n"
        f"run_sweep({str(spec_path)!r}, {str(out_dir)!r}, workers={workers}, force=True, "
        "progress=False)\n"
        "print(json.dumps({'wall': time.perf_counter() - t0, 'maxrss_kb': "
        "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))\n")
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                       env=env, cwd=tempfile.gettempdir())
    return json.loads(r.stdout.strip().splitlines()[-1])


def _trivial(job):
    return {"y": job * job}


def _overhead(workers: int, n: int, tmp: Path) -> float:
    import tempfile
    import time

    from lindelta.sweep.executors import make_executor, run_journaled

    # a fresh journal each time: a journal of an earlier repeat would skip every job
    journal = Path(tempfile.mkdtemp(dir=tmp)) / "trivial.jsonl"
    with make_executor(workers=workers) as ex:
        t0 = time.perf_counter()
        k = sum(1 for _ in run_journaled(_trivial, range(n), journal, ex,
                                         key=str, total=n, progress=False))
        return k / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", default="HEAD~1")
    ap.add_argument("--new", default=None, help="a commit instead of this tree")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", type=int, default=1000, choices=(100, 1000))
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / "baseline"
        old.mkdir()
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", a.baseline, "src"],
                              check=True, capture_output=True).stdout
        (tmp / "b.tar").write_bytes(arch)
        with tarfile.open(tmp / "b.tar") as t:
            t.extractall(old, filter="data")
        new_pp = None
        if a.new:
            newdir = tmp / "new"
            newdir.mkdir()
            arch = subprocess.run(["git", "-C", str(ROOT), "archive", a.new, "src"],
                                  check=True, capture_output=True).stdout
            (tmp / "n.tar").write_bytes(arch)
            with tarfile.open(tmp / "n.tar") as t:
                t.extractall(newdir, filter="data")
            new_pp = str(newdir / "src")
        grid = (10, 10) if a.runs == 100 else (40, 25)
        spec = _sized_sweep(tmp, *grid)
        warm = _sized_sweep(tmp, 2, 2)
        for label, pp in (("new", new_pp), ("old", str(old / "src"))):  # warm numba caches
            _sweep(warm, tmp / f"warm-{label}", a.workers, pp)
        res = {"new": [], "old": []}
        for r in range(a.repeats):
            for label, pp in (("new", new_pp), ("old", str(old / "src"))):
                res[label].append(_sweep(spec, tmp / f"{label}-{r}", a.workers, pp))
        print(f"{a.runs}-run sweep on {a.workers} local workers, {a.repeats} repeats, "
              f"{a.new or 'this tree'} against baseline {a.baseline}:")
        med = {}
        for label in ("new", "old"):
            walls = [x["wall"] for x in res[label]]
            rss = [x["maxrss_kb"] / 1024 for x in res[label]]
            med[label] = statistics.median(walls)
            print(f"  {label}: wall median {med[label]:.2f} s (range {min(walls):.2f}-"
                  f"{max(walls):.2f}), parent peak RSS median {statistics.median(rss):.0f} MB")
        print(f"  new / old = {med['new'] / med['old']:.3f}")
        rates = [_overhead(a.workers, 2000, tmp) for _ in range(a.repeats)]
        print(f"executor overhead: 2,000 trivial jobs through run_journaled on {a.workers} "
              f"workers: median {statistics.median(rates):.0f} jobs/s")


if __name__ == "__main__":
    main()
