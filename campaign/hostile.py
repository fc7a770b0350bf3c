#!/usr/bin/env python
"""The hostile campaign of issue 13: reruns every family of the adversarial
test in numbers at least as large, classifies each case's outcome, prints a
Markdown table of outcomes by class per family and writes every case with
its outcome to ``--out/cases.json`` (and the table to ``--out/summary.md``).

    python campaign/hostile.py --out campaign-results [--quick] [--seed 13] [--force]
    python campaign/hostile.py --out /tmp/one --only fuzz --case 123 --keep   # one case again

Seeded and reproducible: the cases of a family are drawn from
``random.Random(f"{seed}-{family}")``. In-process families run in a child
process under a watchdog (a case that takes longer than --case-timeout is a
hang, a child that dies is a crash, and the family goes on with the next
case); every subprocess has a timeout. See campaign/README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import FAILURES, outcome  # noqa: E402

IN_PROCESS = ("fuzz", "plant", "physical", "sweep-files", "api", "commands")
SUBPROCESS = ("interrupted-sweeps", "ctrl-c", "concurrent", "dask")
ORDER = IN_PROCESS + SUBPROCESS


def family_table(name):
    if name == "commands":
        import subcommands
        return subcommands.FAMILIES[name]
    if name in IN_PROCESS:
        import inproc
        return inproc.FAMILIES[name]
    import procs
    return procs.FAMILIES[name]


def family_size(name, quick: bool) -> int:
    n = family_table(name)[2]
    return max(2 if name in ("ctrl-c",) else 1, -(-n // 10)) if quick else n


def specs_of(name, seed, n):
    gen = family_table(name)[0]
    return gen(random.Random(f"{seed}-{name}"), n)


def _short(spec: dict) -> dict:
    """The spec as recorded: long texts are cut (the seed regenerates them)."""
    out = {}
    for k, v in spec.items():
        if isinstance(v, str) and len(v) > 4000:
            out[k] = v[:2000] + f"... [{len(v)} characters; regenerate with the seed]"
        else:
            out[k] = v
    return out


# --------------------------------------------------------------------------- #
# child: run in-process cases, report over a pipe
def _make_reference(work: Path) -> Path:
    from common import run_cli, EXAMPLES

    ref = work / "reference-run"
    if not (ref / "results.json").exists():
        rc, so, se, tb, w = run_cli(["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                     str(ref), "--force", "--set", "simulation.duration=0.05",
                                     "--set", "plant.type=\"rigid-rod\""])
        if rc != 0:
            raise RuntimeError(f"reference run failed: {rc} {se} {tb}")
    return ref


def child_main(args) -> int:
    fd = args.event_fd

    def emit(obj):
        os.write(fd, (json.dumps(obj) + "\n").encode())

    import lindelta.cli  # noqa: F401  (sweeps run in-process: --workers 0, which lindelta takes)
    work = Path(args.work)
    fam_dir = work / args.child
    fam_dir.mkdir(parents=True, exist_ok=True)
    ctx = {"work": work, "reference": _make_reference(work)}
    _, run, _ = family_table(args.child)
    specs = specs_of(args.child, args.seed, args.n)
    emit({"ready": True})
    only = None if args.case is None else {args.case}
    for spec in specs[args.start:]:
        i = spec["i"]
        if only is not None and i not in only:
            continue
        emit({"start": i})
        case_dir = fam_dir / f"case-{i:04d}"
        shutil.rmtree(case_dir, ignore_errors=True)
        case_dir.mkdir(parents=True)
        t0 = time.perf_counter()
        try:
            res = run(spec, case_dir, ctx)
        except Exception as exc:  # noqa: BLE001 - a bug of the campaign itself
            import traceback
            res = outcome("campaign-error", f"{type(exc).__name__}: {exc}",
                          traceback=traceback.format_exc()[-3000:])
        res["wall_s"] = round(time.perf_counter() - t0, 3)
        if not args.keep:
            shutil.rmtree(case_dir, ignore_errors=True)
        emit({"done": i, "outcome": res})
    emit({"end": True})
    return 0


# --------------------------------------------------------------------------- #
# parent: the watchdog of an in-process family
def run_in_process_family(name, args, work: Path, n: int, log) -> dict:
    results = {}
    start = 0
    specs = specs_of(name, args.seed, n)
    while start < n:
        r, w = os.pipe()
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", name, "--seed",
               str(args.seed), "--n", str(n), "--work", str(work), "--start", str(start),
               "--event-fd", str(w)]
        if args.keep:
            cmd.append("--keep")
        if args.case is not None:
            cmd += ["--case", str(args.case)]
        with open(work / f"child-{name}.log", "ab") as lf:
            child = subprocess.Popen(cmd, pass_fds=(w,), stdout=lf, stderr=lf,
                                     start_new_session=True, cwd=str(work))
        os.close(w)
        buf = b""
        current, timeout, ended = None, args.startup_timeout, False
        with os.fdopen(r, "rb", buffering=0) as pipe:
            while True:
                ready, _, _ = select.select([pipe], [], [], timeout)
                if not ready:  # a hang
                    _kill(child)
                    if current is None:
                        raise RuntimeError(f"{name}: the child did not start within "
                                           f"{args.startup_timeout} s (see {work}/child-{name}.log)")
                    results[current] = outcome("hang", f"no result within {timeout:g} s; the "
                                                       f"case was killed", wall_s=timeout)
                    log(f"  {name} case {current}: HANG")
                    start = current + 1
                    break
                chunk = pipe.read(65536)
                if not chunk:  # the child died
                    rc = child.wait()
                    if ended:
                        start = n
                    elif current is None:
                        raise RuntimeError(f"{name}: the child died at start (exit {rc}; see "
                                           f"{work}/child-{name}.log)")
                    else:
                        results[current] = outcome("traceback", f"the process died running "
                                                                f"this case (exit status {rc})")
                        log(f"  {name} case {current}: CRASH {rc}")
                        start = current + 1
                    break
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    ev = json.loads(line)
                    if "ready" in ev:
                        timeout = args.case_timeout
                    elif "start" in ev:
                        current = ev["start"]
                    elif "done" in ev:
                        results[ev["done"]] = ev["outcome"]
                        cls = ev["outcome"]["class"]
                        if cls in FAILURES or cls == "campaign-error":
                            log(f"  {name} case {ev['done']}: {cls}: {ev['outcome']['detail'][:200]}")
                        current = None
                    elif "end" in ev:
                        ended = True
        if child.poll() is None:
            try:
                child.wait(30)
            except subprocess.TimeoutExpired:
                _kill(child)
        if args.case is not None:
            break
    return {i: (specs[i], results[i]) for i in sorted(results)}


def _kill(child):
    import signal

    try:
        os.killpg(child.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    child.wait()


def run_subprocess_family(name, args, work: Path, n: int, ctx, log) -> dict:
    import procs

    if name == "dask":
        why = procs.dask_available()
        if why:
            return {0: ({"i": 0, "kind": "all"}, outcome("skipped", why))}
    _, run, _ = family_table(name)
    specs = specs_of(name, args.seed, n)
    fam_dir = work / name
    fam_dir.mkdir(parents=True, exist_ok=True)
    out = {}
    for spec in specs:
        if args.case is not None and spec["i"] != args.case:
            continue
        case_dir = fam_dir / f"case-{spec['i']:04d}"
        shutil.rmtree(case_dir, ignore_errors=True)
        case_dir.mkdir(parents=True)
        t0 = time.perf_counter()
        try:
            res = run(spec, case_dir, ctx)
        except Exception as exc:  # noqa: BLE001
            import traceback
            res = outcome("campaign-error", f"{type(exc).__name__}: {exc}",
                          traceback=traceback.format_exc()[-3000:])
        res["wall_s"] = round(time.perf_counter() - t0, 3)
        if res["class"] in FAILURES or res["class"] == "campaign-error":
            log(f"  {name} case {spec['i']}: {res['class']}: {res['detail'][:200]}")
        if not args.keep:
            shutil.rmtree(case_dir, ignore_errors=True)
        out[spec["i"]] = (spec, res)
    return out


# --------------------------------------------------------------------------- #
COLUMNS = (("traceback", "tracebacks"), ("hang", "hangs"),
           ("false-complete", "complete but not"), ("files-lost", "user files lost"))


def table(per_family: dict, wall: dict) -> str:
    lines = ["| family | cases | outcomes | tracebacks | hangs | complete but not | "
             "user files lost | other failures | wall s |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    tot = {k: 0 for k in ("n", "traceback", "hang", "false-complete", "files-lost", "other")}
    for fam, cases in per_family.items():
        counts = {}
        for _, res in cases.values():
            counts[res["class"]] = counts.get(res["class"], 0) + 1
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda x: -x[1])
                             if k not in FAILURES)
        other = sum(v for k, v in counts.items()
                    if k in ("unclean", "wrong-outcome", "campaign-error"))
        row = [counts.get(k, 0) for k, _ in COLUMNS]
        tot["n"] += len(cases)
        for (k, _), v in zip(COLUMNS, row):
            tot[k] += v
        tot["other"] += other
        lines.append(f"| {fam} | {len(cases)} | {outcomes or '-'} | " +
                     " | ".join(str(v) for v in row) + f" | {other} | {wall.get(fam, 0):.0f} |")
    lines.append(f"| **all** | {tot['n']} | | {tot['traceback']} | {tot['hang']} | "
                 f"{tot['false-complete']} | {tot['files-lost']} | {tot['other']} | "
                 f"{sum(wall.values()):.0f} |")
    return "\n".join(lines)


def failures_text(per_family: dict, args) -> str:
    rows = []
    for fam, cases in per_family.items():
        for i, (spec, res) in cases.items():
            if res["class"] in FAILURES or res["class"] == "campaign-error":
                what = spec.get("name") or "; ".join(spec.get("desc", []) if isinstance(
                    spec.get("desc"), list) else [str(spec.get("desc", ""))]) or \
                    json.dumps({k: v for k, v in spec.items() if k != "text"})[:200]
                rows.append(f"- **{fam} #{i}** `{res['class']}`: {res['detail'][:300]} "
                            f"(case: {what[:200]}; rerun: `python campaign/hostile.py --out "
                            f"/tmp/case --only {fam} --case {i} --seed {args.seed}"
                            f"{' --quick' if args.quick else ''} --keep`)")
    return "\n".join(rows) if rows else "none"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="directory for cases.json and summary.md (new or empty, "
                                  "or --force)")
    ap.add_argument("--force", action="store_true",
                    help="write into a directory that holds an earlier campaign's results")
    ap.add_argument("--quick", action="store_true", help="a tenth of each family")
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--only", default=None,
                    help=f"comma-separated families (default all: {','.join(ORDER)})")
    ap.add_argument("--case", type=int, default=None, help="with --only FAMILY: one case")
    ap.add_argument("--keep", action="store_true", help="keep the cases' work directories")
    ap.add_argument("--work", default=None, help="work directory (default: a new temporary one)")
    ap.add_argument("--case-timeout", type=float, default=120.0,
                    help="seconds an in-process case may take before it is a hang")
    ap.add_argument("--startup-timeout", type=float, default=600.0)
    # internal: the child process of an in-process family
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--start", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--event-fd", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child_main(args)
    if not args.out:
        ap.error("--out is required")
    fams = ORDER if not args.only else tuple(f.strip() for f in args.only.split(","))
    for f in fams:
        if f not in ORDER:
            ap.error(f"unknown family {f!r}; choose from {', '.join(ORDER)}")
    if args.case is not None and len(fams) != 1:
        ap.error("--case needs exactly one family in --only")

    from lindelta.errors import LindeltaError
    from lindelta.io import OutputDir, atomic_write_json, atomic_write_text

    try:
        od = OutputDir(args.out, force=args.force)
    except LindeltaError as exc:
        print(f"hostile.py: error: {exc}", file=sys.stderr)
        return 2
    cases_path, summary_path = od.file("cases.json"), od.file("summary.md")
    od.start()
    made_work = args.work is None
    work = Path(args.work or tempfile.mkdtemp(prefix="lindelta-campaign-")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    per_family, wall = {}, {}
    ctx = {"work": work}

    def run_family(fam):
        n = family_size(fam, args.quick)
        log(f"{fam}: {n} cases ...")
        t0 = time.perf_counter()
        if fam in IN_PROCESS:
            res = run_in_process_family(fam, args, work, n, log)
        else:
            if fam in ("interrupted-sweeps", "dask") and "sweep_ref" not in ctx:
                import procs
                ctx["sweep_ref"] = procs.reference_sweep(work)
            res = run_subprocess_family(fam, args, work, n, ctx, log)
        wall[fam] = time.perf_counter() - t0
        per_family[fam] = res
        log(f"{fam}: done in {wall[fam]:.0f} s")

    def lane(names, errors):
        try:
            for fam in names:
                run_family(fam)
        except BaseException as exc:  # noqa: BLE001 - reported after the other lane
            errors.append(exc)

    import threading

    errors = []
    try:
        if any(f in SUBPROCESS for f in fams):
            ctx["reference"] = _reference_subprocess(work)
        # two lanes on the two cores: the sweeps that start worker pools (B) beside
        # everything else (A); each lane runs its families one after the other
        lane_b = [f for f in fams if f in ("interrupted-sweeps", "dask")]
        lane_a = [f for f in fams if f not in lane_b]
        tb = threading.Thread(target=lane, args=(lane_b, errors), daemon=True)
        tb.start()
        lane(lane_a, errors)
        tb.join()
        if errors:
            raise errors[0]
    finally:
        if made_work and not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    per_family = {f: per_family[f] for f in fams if f in per_family}
    tab = table(per_family, wall)
    fails = failures_text(per_family, args)
    doc = {"campaign": "lindelta issue 13 hostile families", "seed": args.seed,
           "quick": args.quick, "families": list(per_family), "wall_s": round(
               time.perf_counter() - t_all, 1),
           "failure_classes": list(FAILURES),
           "cases": [{"family": fam, "i": i, "spec": _short(spec), "outcome": res}
                     for fam, cases in per_family.items() for i, (spec, res) in cases.items()]}
    atomic_write_json(cases_path, doc)
    head = (f"# lindelta hostile campaign (seed {args.seed}{', quick' if args.quick else ''})\n\n"
            f"Failure classes: {', '.join(FAILURES)}. Every other class is an outcome "
            f"(refused: exit 2 with one line; complete: exit 0 and checked against its time "
            f"series; incomplete: exit 1 marked incomplete; ...).\n\n")
    atomic_write_text(summary_path, head + tab + "\n\n## Failures\n\n" + fails + "\n")
    od.finish()
    print(tab)
    print()
    print("Failures:", fails if fails != "none" else "none")
    bad = any(res["class"] in FAILURES or res["class"] == "campaign-error"
              for cases in per_family.values() for _, res in cases.values())
    return 1 if bad else 0


def _reference_subprocess(work: Path) -> Path:
    """A finished simulate output (copied into some --force directories as
    'an earlier run')."""
    from common import EXAMPLES

    ref = work / "reference-run"
    if not (ref / "results.json").exists():
        subprocess.run([sys.executable, "-m", "lindelta", "simulate",
                        str(EXAMPLES / "paper_ctc.toml"), "--out", str(ref), "--force", "--set",
                        "simulation.duration=0.05", "--set", "plant.type=\"rigid-rod\""],
                       check=True, capture_output=True, timeout=300)
    return ref


if __name__ == "__main__":
    sys.exit(main())
