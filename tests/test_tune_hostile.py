"""lindelta tune on hostile inputs (issue 18): every candidate failing, a best
gain on a bound, a seed numpy cannot take, a population or a search too large
to run, a window as long as the run; and its progress shown per run."""

from __future__ import annotations

import json
import math

import pytest

from lindelta.cli import main
from lindelta.compare import tune
from lindelta.compare.tune import MAX_POPULATION, MAX_TRIALS, run_tune
from lindelta.errors import SimulationError

BASE = """
[tune]
metric = "ise"
seed = 3
maxiter = 8
popsize = 6
[tune.bounds]
kv = [{lo}, {hi}]
[base.controller]
type = "ctc"
model = "rigid-rod"
kp = 400.0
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

#: ADRC held to 0.5 N, which cannot hold the platform up: every run leaves the
#: tracking bound whatever omega_c is
ALL_FAIL = """
[tune]
metric = "ise"
seed = 1
maxiter = 2
popsize = 3
[tune.bounds]
omega_c = [30.0, 40.0]
[base.controller]
type = "adrc"
omega_c = 35.0
omega_o = 2000.0
[base.plant]
type = "rigid-rod"
[base.trajectory]
type = "hold"
point = [0.0, 0.0, 0.4]
[base.simulation]
duration = 0.5
start = [0.006, 0.008, 0.4]
force_limit = 0.5
"""


def _cli(tmp_path, text, capsys):
    cfg = tmp_path / "t.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    rc = main(["tune", str(cfg), "--out", str(out), "--workers", "0"])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err, out


def test_every_candidate_failing_is_a_failure_not_a_best(tmp_path, capsys):
    """Before: exit 0, "converged": true, a best.toml with a failed
    candidate's gains and "best ise = 1e+30" printed."""
    rc, out_text, err, out = _cli(tmp_path, ALL_FAIL, capsys)
    assert rc != 0
    assert "1e+30" not in out_text + err and "best ise" not in out_text
    said = [ln for ln in err.splitlines() if ln.startswith("lindelta")]
    assert len(said) == 1 and "no candidate gave a value of ise" in said[0], err
    assert "no best.toml" in said[0] and "trials.csv" in said[0]
    assert not (out / "best.toml").exists()
    s = json.loads((out / "tune.json").read_text())
    assert s["status"] == "failed" and s["converged"] is False
    assert s["best"] is None and s["best_value"] is None
    assert s["n_failed"] == s["n_trials"] > 0
    assert "1e+30" not in (out / "tune.json").read_text()
    rows = (out / "trials.csv").read_text().splitlines()[1:]
    assert len(rows) == s["n_trials"] and all(",,False," in r for r in rows)


def test_a_best_gain_on_a_bound_is_said(tmp_path, capsys):
    """ISE of CTC on its model is minimal at kv = sqrt(kp) = 20 1/s
    (docs/controllers.md); bounds [30, 200] hold the optimum outside, so the
    best sits on the lower bound: said in the summary line, as a warning, in
    tune.json and in best.toml."""
    rc, out_text, err, out = _cli(tmp_path, BASE.format(lo=30.0, hi=200.0), capsys)
    assert rc == 0
    s = json.loads((out / "tune.json").read_text())
    assert s["status"] == "complete" and s["on_bound"] == {"kv": "low"}
    assert 30.0 <= s["best"]["kv"] < 30.0 * 1.05
    assert "kv on its lower bound" in out_text
    assert "lindelta: warning: kv = " in err and "lower bound of [tune.bounds] kv = [30, 200]" \
        in err and "may lie below it" in err
    assert "# kv = " in (out / "best.toml").read_text()


def test_a_best_gain_inside_the_bounds_is_not_flagged(tmp_path):
    s = run_tune(_write(tmp_path, BASE.format(lo=2.0, hi=200.0)), tmp_path / "o", workers=0,
                 progress=False)
    assert s["on_bound"] == {} and abs(s["best"]["kv"] - 20.0) < 2.0
    assert "# kv" not in (tmp_path / "o" / "best.toml").read_text()


def _write(tmp_path, text):
    cfg = tmp_path / "t.toml"
    cfg.write_text(text)
    return cfg


@pytest.mark.parametrize("edits, words", [
    ([("seed = 3", "seed = 1e20")], ["[tune] seed", "[0, 4294967295]", "100000000000000000000"]),
    ([("seed = 3", "seed = -1")], ["[tune] seed", "[0, 4294967295]"]),
    ([("popsize = 6", "popsize = 0")], ["[tune] popsize", ">= 1"]),
    ([("popsize = 6", "popsize = 100000")], ["[tune] popsize", "100,000 runs per generation",
                                             f"at most {MAX_POPULATION:,}"]),
    ([("maxiter = 8", "maxiter = 100000")], ["[tune] maxiter", "600,006 trials", "core-hours",
                                             f"at most {MAX_TRIALS:,} trials"]),
    ([("maxiter = 8", "maxiter = 1000"), ("duration = 1.0", "duration = 3000.0")],
     ["[tune] maxiter", "6,006 runs", "3.6e+10 steps", "core-hours", "at most 5e+09 steps"]),
    ([("seed = 3", "seed = 3\nwindow = 1.0")], ["[tune] window", "1 s", "[simulation] duration"]),
])
def test_hostile_options_are_refused_before_anything_runs(tmp_path, capsys, edits, words):
    """Before: a seed of 1e20 (or -1) gave a numpy traceback; popsize =
    100000 ran for minutes without progress; a window as long as the run made
    every metric undefined."""
    text = BASE.format(lo=2.0, hi=200.0)
    for old, new in edits:
        text = text.replace(old, new)
    rc, _, err, out = _cli(tmp_path, text, capsys)
    assert rc == 2, err
    assert err.startswith("lindelta: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists()


def test_progress_moves_within_a_generation(tmp_path, monkeypatch):
    """The bar moves per run, not once a whole generation is done (before, a
    population of 100,000 showed nothing for minutes)."""
    import tqdm as tqdm_mod

    scored = [0]
    seen = []
    real = tune._score_job

    def counting(job, spec):
        scored[0] += 1
        return real(job, spec)

    class Bar:
        def __init__(self, *a, desc=None, **kw):
            self.desc = desc

        def update(self, n=1):
            if self.desc == "tune":
                seen.append((n, scored[0]))

        def close(self):
            pass

    monkeypatch.setattr(tune, "_score_job", counting)
    monkeypatch.setattr(tqdm_mod, "tqdm", Bar)
    text = BASE.format(lo=2.0, hi=200.0).replace("maxiter = 8", "maxiter = 1")
    s = run_tune(_write(tmp_path, text), tmp_path / "o", workers=0, progress=True)
    pop = tune.population(6, 1)
    assert sum(n for n, _ in seen) == s["n_trials"] == 2 * pop
    assert seen[0][1] < pop, seen           # the first step before the generation ended
    assert math.isfinite(s["best_value"])


def test_a_failed_tune_leaves_no_earlier_best_behind(tmp_path, capsys):
    """A failed tune with --force into the directory of a tune that succeeded:
    the earlier best.toml (lindelta's) does not stay beside the failure."""
    out = tmp_path / "out"
    run_tune(_write(tmp_path, BASE.format(lo=2.0, hi=200.0)), out, workers=0, progress=False)
    assert (out / "best.toml").exists()
    cfg = tmp_path / "fail.toml"
    cfg.write_text(ALL_FAIL)
    with pytest.raises(SimulationError, match="no candidate gave a value"):
        run_tune(cfg, out, workers=0, progress=False, force=True)
    assert not (out / "best.toml").exists()
    assert json.loads((out / "tune.json").read_text())["status"] == "failed"
