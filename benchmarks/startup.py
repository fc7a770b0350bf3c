"""Start-up of the command line: ``lindelta --help`` and every subcommand's
``--help``, this tree side by side with an earlier commit.

    python benchmarks/startup.py [--base COMMIT] [--base-tree DIR] [--rounds N]

Each measurement is the wall time of a fresh ``python -m lindelta ...
--help`` process (what a user waits for, the interpreter's own start-up
included), with ``PYTHONPATH`` set to the tree's ``src/`` and the same
virtual environment. The earlier commit is checked out in a git worktree
(``--base-tree``, default /tmp/base<COMMIT>; made with ``git worktree add``
if it is not there). The two trees alternate command by command within each
round, so that the load of a shared machine falls on both alike; medians
over the rounds and their ratio are printed as a Markdown table. Goal: at
most 0.3 s for every line.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the commit before plug-ins by name and lazy imports
BASE = "52e2b0e"
#: the goal of every line, s
GOAL_S = 0.3


def commands() -> list:
    """The subcommands of this tree (its own table: nothing is imported but
    the command line module)."""
    sys.path.insert(0, str(ROOT / "src"))
    try:
        from lindelta.cli import COMMANDS
    finally:
        sys.path.pop(0)
    return list(COMMANDS)


def base_tree(commit: str, tree: Path | None) -> Path:
    tree = tree or Path(f"/tmp/base{commit[:2]}")
    if not (tree / "src" / "lindelta").is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit],
                       check=True, capture_output=True)
    return tree


def once(src: Path, args: list) -> float:
    """Wall time (s) of one fresh ``python -m lindelta *args`` under ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "lindelta", *args], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=600)
    took = time.perf_counter() - t0
    if r.returncode:
        raise SystemExit(f"lindelta {' '.join(args)} failed under {src}: "
                         f"{r.stderr.decode()[-500:]}")
    return took


def measure(rounds: int = 5, base: str = BASE, tree: Path | None = None) -> list:
    """[(command line, median this tree s, median base s, spread this tree)]."""
    old = base_tree(base, tree) / "src"
    new = ROOT / "src"
    lines = [["--help"]] + [[c, "--help"] for c in commands()]
    for args in lines:  # once each, untimed: the trees' bytecode caches are written
        once(new, args)
        once(old, args)
    times = {(tuple(a), w): [] for a in lines for w in ("new", "old")}
    for k in range(rounds):
        for args in lines:
            order = (("new", new), ("old", old)) if k % 2 == 0 else (("old", old), ("new", new))
            for w, src in order:
                times[(tuple(args), w)].append(once(src, args))
    out = []
    for args in lines:
        a, b = times[(tuple(args), "new")], times[(tuple(args), "old")]
        out.append(("lindelta " + " ".join(args), statistics.median(a), statistics.median(b),
                    (min(a), max(a))))
    return out


def markdown(res, base: str = BASE, rounds: int = 5) -> str:
    lines = [f"| command | this tree (median of {rounds}) | {base} | ratio | at most "
             f"{GOAL_S:g} s |", "|---|---|---|---|---|"]
    for cmd, new, old, _ in res:
        lines.append(f"| `{cmd}` | {new:.3f} s | {old:.3f} s | {old / new:.1f}x faster | "
                     f"{'yes' if new <= GOAL_S else 'no'} |")
    return "\n".join(lines)


def bench_startup(rounds: int = 5, base: str = BASE):
    """Rows for benchmarks/run.py (BENCHMARKS.md); also printed."""
    res = measure(rounds, base)
    print(markdown(res, base, rounds))
    return [{"target": f"start-up: `{cmd}`", "goal": f"<= {GOAL_S:g} s wall",
             "measured": f"{new:.3f} s", "spread": f"{lo:.3f}-{hi:.3f} s",
             "baseline": f"{old:.3f} s ({base})", "ratio": f"{old / new:.1f}x",
             "met": "yes" if new <= GOAL_S else "no",
             "note": f"fresh process, median of {rounds}, interleaved with {base}"}
            for cmd, new, old, (lo, hi) in res]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default=BASE, help=f"the earlier commit (default {BASE})")
    ap.add_argument("--base-tree", type=Path, default=None,
                    help="its worktree (default /tmp/base<first two digits of COMMIT>)")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    res = measure(args.rounds, args.base, args.base_tree)
    print(markdown(res, args.base, args.rounds))


if __name__ == "__main__":
    main()
