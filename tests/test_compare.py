"""lindelta compare and lindelta tune: metrics against hand computations, the
ranking, resume, bad input reported before anything runs, and a tuned gain
against the analytic optimum of the second-order error system."""

from __future__ import annotations

import csv
import json
import math
import types

import numpy as np
import pytest

from lindelta.cli import main
from lindelta.compare.metrics import compare_metrics
from lindelta.compare.run import run_compare
from lindelta.compare.tune import run_tune
from lindelta.errors import ConfigError

SMALL = """
description = "small bench"
[compare]
window = 0.2
settle_tol = 0.002
metrics = ["rmse", "max_error", "force_tv"]
[base.plant]
type = "rigid-rod"
[base.trajectory]
type = "hold"
point = [0.01, 0.01, 0.45]
[base.simulation]
duration = 1.0
start = [0.01, 0.01, 0.45]
[controllers.pdg]
type = "pd-gravity"
omega_n = 30.0
zeta = 1.0
[controllers.adrc]
type = "adrc"
omega_c = 30.0
omega_o = 150.0
[controllers.pid]
type = "pid"
kp = 2500.0
ki = 200.0
kd = 350.0
[scenarios.still]
description = "hold, nothing else"
[scenarios.push]
description = "5 N on rail 1"
disturbance_force = [5.0, 0.0, 0.0]
[scenarios.heavy]
payload = 0.5
"""


def test_metrics_by_hand():
    t = np.linspace(0.0, 2.0, 201)
    e = np.zeros((t.size, 3))
    e[:, 0] = 0.01 * np.exp(-5 * t)
    e[:, 1] = 1e-4
    f = np.zeros((t.size, 3))
    f[::2, 2] = 1.0                                      # a square wave of 1 N
    res = types.SimpleNamespace(t=t, p=np.zeros_like(e), p_ref=e, f=f)
    m = compare_metrics(res, window=1.0, settle_tol=2e-4)
    after = t >= 1.0
    assert math.isclose(m["rmse_x"], np.sqrt(np.mean(e[after, 0] ** 2)))
    assert math.isclose(m["rmse_y"], 1e-4) and m["rmse_z"] == 0.0
    assert math.isclose(m["max_error"], np.hypot(0.01 * np.exp(-5.0), 1e-4))
    # |e| <= 2e-4 once 0.01 exp(-5 t) <= sqrt(4e-8 - 1e-8): t = ln(0.01 / 1.732e-4) / 5
    ts = math.log(0.01 / math.sqrt(3e-8)) / 5
    assert abs(m["settling_time"] - ts) <= 0.01 + 1e-12
    # ISE: int (1e-4 exp(-10 t) + 1e-8) dt over [0, 2]
    assert math.isclose(m["ise"], 1e-5 * (1 - math.exp(-20)) + 2e-8, rel_tol=1e-3)
    # 199 jumps of 1 N over the 1.99 s of applied samples
    assert math.isclose(m["force_tv"], 199 / 1.99)
    assert m["peak_force"] == 1.0


def test_compare_ranks_resumes_and_draws(tmp_path):
    cfg = tmp_path / "bench.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "out"
    res = run_compare(cfg, out, workers=0, progress=False)
    assert res["n_runs"] == 9 and res["n_resumed"] == 0
    by = {r["id"]: r for r in res["records"]}
    assert all(r["complete"] for r in res["records"])
    # the defining difference: ADRC rejects the push, PD + G keeps a deflection
    assert by["adrc|push"]["metrics"]["max_error"] > 1e-4      # it was pushed
    assert by["adrc|push"]["metrics"]["rmse"] < by["pdg|push"]["metrics"]["rmse"] / 10
    assert by["pdg|still"]["metrics"]["rmse"] < 1e-9           # exact G on the still task
    # the ranked table: best first, with the numbers of the metrics file
    md = (out / "ranking.md").read_text()
    rows = [ln for ln in md.split("## rmse ")[1].split("##")[0].splitlines()
            if ln.startswith("| 1 ") or ln.startswith("| 2 ") or ln.startswith("| 3 ")]
    assert len(rows) == 3
    with open(out / "ranking_rmse.csv", newline="") as fh:
        rk = list(csv.DictReader(fh))
    mean = [float(r["mean_rank"]) for r in rk]
    assert mean == sorted(mean)
    with open(out / "metrics.csv", newline="") as fh:
        mc = {(r["controller"], r["scenario"]): r for r in csv.DictReader(fh)}
    assert math.isclose(float(mc[("adrc", "push")]["rmse"]),
                        by["adrc|push"]["metrics"]["rmse"])
    for name in ("overview.png", "traces_still.png", "traces_push.png", "traces_heavy.png"):
        assert (out / name).stat().st_size > 10_000
    # resume: nothing left to run
    again = run_compare(cfg, out, workers=0, progress=False)
    assert again["n_resumed"] == 9
    # another comparison in the same directory is refused
    cfg.write_text(SMALL.replace("omega_o = 150.0", "omega_o = 160.0"))
    with pytest.raises(Exception, match="holds a different comparison"):
        run_compare(cfg, out, workers=0, progress=False)


@pytest.mark.parametrize("edit, words", [
    (('type = "adrc"', 'type = "adr"'), ["[controllers.adrc] type", "got 'adr'", "did you mean 'adrc'",
                                             "pd-gravity", "sliding-mode", "eso-pd"]),
    (("omega_o = 150.0", "omega_o = 20.0"), ["controller 'adrc'", "omega_o", "omega_c"]),
    (("zeta = 1.0", "zeta = -0.5"), ["controller 'pdg'", "negative damping"]),
    (("[scenarios.heavy]\npayload = 0.5",
      "[scenarios.far]\ntrajectory = { type = 'hold', point = [0.5, 0.0, 0.45] }"),
     ["scenario 'far'", "cannot run", "[trajectory]"]),
])
def test_bad_input_is_reported_by_name_before_anything_runs(tmp_path, capsys, edit, words):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(SMALL.replace(*edit))
    out = tmp_path / "out"
    assert main(["compare", str(cfg), "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lindelta: error: ") and err.count("\n") == 1
    for w in words:
        assert w in err, (w, err)
    assert not out.exists()


TUNE = """
[tune]
metric = "ise"
seed = 3
maxiter = 8
popsize = 6
[tune.bounds]
kv = [2.0, 200.0]
[base.controller]
type = "ctc"
model = "rigid-rod"
kp = {kp}
kv = 40.0
[base.plant]
type = "rigid-rod"
[base.trajectory]
type = "hold"
point = [0.0, 0.0, 0.4]
[base.simulation]
duration = 1.0
start = [0.006, 0.008, 0.4]
"""


def test_tune_finds_the_ise_optimum_of_the_error_system(tmp_path):
    """CTC with a perfect model from rest 10 mm off a set point: each joint's
    error is e0 phi(t) with phi'' + Kv phi' + Kp phi = 0, so
    ISE = e0^2 (Kv / (2 Kp) + 1 / (2 Kv)) (docs/controllers.md), minimal at
    Kv = sqrt(Kp), zeta = 1/2. Tuned: within 10 % of it (measured 1.6 %), and
    the run's ISE within 2 % of the closed form at the tuned gain."""
    kp = 400.0
    cfg = tmp_path / "tune.toml"
    cfg.write_text(TUNE.format(kp=kp))
    s = run_tune(cfg, tmp_path / "out", workers=0, progress=False)
    kv = s["best"]["kv"]
    assert abs(kv - math.sqrt(kp)) / math.sqrt(kp) < 0.10, kv
    e0 = 0.01
    ise = e0 ** 2 * (kv / (2 * kp) + 1 / (2 * kv))
    assert abs(s["best_value"] - ise) / ise < 0.02
    out = tmp_path / "out"
    best = (out / "best.toml").read_text()
    assert "[controller]" in best and f"kv = {json.dumps(kv)}" in best
    import tomllib
    frag = tomllib.loads(best)["controller"]
    assert frag["type"] == "ctc" and frag["kp"] == kp
    with open(out / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == s["n_trials"] and min(float(r["ise"]) for r in rows) == s["best_value"]
    assert (out / "convergence.png").stat().st_size > 10_000
    # seeded: the same file gives the same gains
    s2 = run_tune(cfg, tmp_path / "out2", workers=0, progress=False)
    assert s2["best"] == s["best"]


def test_tune_refuses_bounds_on_unknown_or_conflicting_keys(tmp_path):
    cfg = tmp_path / "t.toml"
    cfg.write_text(TUNE.format(kp=400.0).replace("kv = [2.0, 200.0]", "kd = [2.0, 200.0]"))
    with pytest.raises(ConfigError, match=r"\[tune.bounds\] kd: not a key of controller 'ctc'"):
        run_tune(cfg, tmp_path / "o", workers=0, progress=False)
    cfg.write_text(TUNE.format(kp=400.0).replace("kv = [2.0, 200.0]", "zeta = [0.1, 2.0]"))
    with pytest.raises(ConfigError, match="not both"):
        run_tune(cfg, tmp_path / "o", workers=0, progress=False)
    assert not (tmp_path / "o").exists()


def test_ctrl_c_during_a_comparison_says_how_many_runs_are_saved_and_resumes(
        tmp_path, capsys, monkeypatch):
    """A comparison's Ctrl-C says, in one line, how many runs are saved and to
    resume with the same command (without --force: with it, it would start
    over); the same command then runs only the rest. Before, the CLI's
    fallback named the directory and advised --force."""
    import lindelta.sweep.executors as executors

    cfg = tmp_path / "bench.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "out"
    journaled = executors.run_journaled

    def two_then_ctrl_c(*args, **kwargs):
        for k, item in enumerate(journaled(*args, **kwargs)):
            yield item
            if k == 1:
                raise KeyboardInterrupt

    monkeypatch.setattr(executors, "run_journaled", two_then_ctrl_c)
    assert main(["compare", str(cfg), "--out", str(out), "--workers", "0"]) == 130
    err = capsys.readouterr().err
    said = [ln for ln in err.splitlines() if ln.startswith("lindelta")]
    assert len(said) == 1, err
    # what is on disk: the two yielded runs and the rest of their batch
    saved = len((out / "runs.jsonl").read_text().splitlines())
    assert 2 <= saved < 9
    assert said[0] == (f"lindelta: interrupted; {saved} of 9 runs are saved in {out}: run the "
                       f"same command again to resume"), err
    monkeypatch.setattr(executors, "run_journaled", journaled)
    res = run_compare(cfg, out, workers=0, progress=False)
    assert res["n_resumed"] == saved and len(res["records"]) == 9
