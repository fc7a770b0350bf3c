"""lindelta compare on hostile inputs (issue 18): a settling window as long
as the runs, work and traces too large to run or keep, and a complete run
whose metric is undefined (never marked "stopped")."""

from __future__ import annotations

import csv

import pytest

from lindelta.cli import main
from lindelta.compare.run import run_compare
from lindelta.compare.spec import MAX_PAIRS, MAX_TRACE_SAMPLES

SMALL = """
[compare]
window = 0.1
settle_tol = 0.001
[base.plant]
type = "rigid-rod"
[base.trajectory]
type = "hold"
point = [0.01, 0.01, 0.45]
[base.simulation]
duration = 0.5
start = [0.01, 0.01, 0.45]
[controllers.pdg]
type = "pd-gravity"
omega_n = 30.0
zeta = 1.0
[controllers.pid]
type = "pid"
kp = 2500.0
ki = 200.0
kd = 350.0
[scenarios.still]
description = "hold, nothing else"
[scenarios.push]
disturbance_force = [5.0, 0.0, 0.0]
"""


def _cli(tmp_path, text, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    rc = main(["compare", str(cfg), "--out", str(out), "--workers", "0"])
    return rc, capsys.readouterr(), out


def _many_scenarios(n):
    return "".join(f"[scenarios.s{i}]\n" for i in range(n))


@pytest.mark.parametrize("edits, words", [
    # before: exit 0, every metric null, every run "stopped", every rank 1.00
    ([("window = 0.1", "window = 2.0")],
     ["[compare] window", "2 s", "0.5 s", "[simulation] duration", "shorter than 0.5 s"]),
    ([("window = 0.1", "window = 0.5")], ["[compare] window", "0.5 s"]),
    ([("\n[scenarios.push]", "\n[scenarios.long]\nsimulation = { duration = 0.05 }\n"
                             "[scenarios.push]")],
     ["[compare] window", "scenario 'long'", "0.05 s"]),
    # before: trace_every = 0 was taken as 1 without a word
    ([("window = 0.1", "window = 0.1\ntrace_every = 0")], ["[compare] trace_every", ">= 1"]),
    # the work: 2 controllers x 2 scenarios of 4000 s at 1 kHz with 1000
    # physics steps per period, 1.6e10 steps
    ([("duration = 0.5", "duration = 4000.0"),
      ('type = "rigid-rod"', 'type = "rigid-rod"\nphysics_dt = 1e-6')],
     ["[controllers] x [scenarios]", "4 runs", "1.6e+10 steps", "core-hours",
      "at most 5e+09 steps"]),
    # 4 runs of 3000 s at 1 kHz with every sample kept: 1.2e7 trace samples
    ([("window = 0.1", "window = 0.1\ntrace_every = 1"), ("duration = 0.5", "duration = 3000.0")],
     ["[compare] trace_every", "12,000,004 samples of error traces",
      f"at most {MAX_TRACE_SAMPLES:,}"]),
])
def test_hostile_comparisons_are_refused_before_anything_runs(tmp_path, capsys, edits, words):
    text = SMALL
    for old, new in edits:
        text = text.replace(old, new)
    rc, cap, out = _cli(tmp_path, text, capsys)
    assert rc == 2, cap.err
    assert cap.err.startswith("lindelta: error: ") and cap.err.count("\n") == 1, cap.err
    for w in words:
        assert w in cap.err, (w, cap.err)
    assert not out.exists()


def test_too_many_pairs_are_refused_by_count(tmp_path, capsys):
    n = MAX_PAIRS // 2 + 1                       # 2 controllers x n scenarios
    rc, cap, out = _cli(tmp_path, SMALL + _many_scenarios(n), capsys)
    assert rc == 2
    assert f"2 controllers x {n + 2} scenarios = {2 * (n + 2):,} runs" in cap.err, cap.err
    assert f"limit of {MAX_PAIRS:,}" in cap.err and not out.exists()


def test_a_complete_run_is_never_marked_stopped(tmp_path):
    """From 2 mm off the set point, settling into a band of 1e-12 m within
    0.5 s never happens (about 1e-8 m left): the runs are complete,
    their settling time is undefined; the tables say "not settled" (ranked
    last), never "stopped", which is kept for runs that stopped early."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL.replace("settle_tol = 0.001", "settle_tol = 1e-12")
                   .replace("start = [0.01, 0.01, 0.45]", "start = [0.012, 0.01, 0.45]"))
    res = run_compare(cfg, tmp_path / "out", workers=0, progress=False)
    assert all(r["complete"] for r in res["records"])
    md = (tmp_path / "out" / "ranking.md").read_text()
    assert "stopped |" not in md and "| stopped" not in md
    sec = md.split("## settling_time")[1].split("\n## ")[0]
    rows = [ln for ln in sec.splitlines() if ln.startswith("| 1 ") or ln.startswith("| 2 ")]
    assert len(rows) == 2 and all(ln.count("not settled") == 2 for ln in rows), sec
    # nobody settled anywhere: both share the last rank (2 of 2), not rank 1
    assert all(ln.rstrip().endswith("| 2.00 |") for ln in rows), rows
    with open(tmp_path / "out" / "ranking_settling_time.csv", newline="") as fh:
        assert {r["mean_rank"] for r in csv.DictReader(fh)} == {"2"}
    # the other metrics have values, ranked 1 and 2
    sec = md.split("## rmse ")[1].split("\n## ")[0]
    assert "not settled" not in sec and "n/a" not in sec
