"""examples/compare_controllers.toml: its saturation scenario is one where the
limit bites during the tracking (the limit against the peak force the
rigid-rod model says the path needs, and a CTC run with and without it), and
the README's table is what the example gives (cells recomputed by running
those pairs the way ``lindelta compare`` does)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta.compare.report import _fmt
from lindelta.compare.run import evaluate
from lindelta.compare.spec import load_compare
from lindelta.trajectories.base import joint_reference

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "compare_controllers.toml"


@pytest.fixture(scope="module")
def spec():
    return load_compare(EXAMPLE)


def job(spec, rid):
    run = next(r for r in spec.runs if r.id == rid)
    o = spec.options
    return (run.id, run.experiment, run.f_ext, o["window"], o["settle_tol"], o["trace_every"])


def test_the_saturation_limit_is_near_the_peak_force_of_its_path(spec):
    sc = spec.scenarios["saturation"]
    run = next(r for r in spec.runs if r.id == "ctc|saturation")
    exp = run.experiment
    robot, limit = exp.robot, sc["force_limit"]
    traj = ld.trajectories.make_trajectory(sc["trajectory"]["type"],
                                           {k: v for k, v in sc["trajectory"].items()
                                            if k != "type"})
    t = np.arange(0.0, exp.resolved["simulation"]["duration"], 1e-3)
    q, qd, qdd = joint_reference(robot, traj, t)
    m = ld.RigidRodModel(robot)
    f = np.array([m.inverse(q[k], qd[k], qdd[k]) for k in range(t.size)])
    G = np.array([m.gravity(q[k]) for k in range(t.size)])
    peak = np.abs(f).max()
    # the comment's numbers: a 6.03 N peak on rail 3, 4.1 N of it gravity, a
    # limit of 95 % of it, above which the path's force lies 20 % of the time
    k, i = np.unravel_index(np.abs(f).argmax(), f.shape)
    assert i == 2 and abs(peak - 6.03) < 0.005 and abs(abs(G[k, i]) - 4.1) < 0.05
    assert 0.94 <= limit / peak <= 0.96
    above = (np.abs(f) > limit).any(axis=1)
    assert 0.18 <= above.mean() <= 0.22
    # in every turn of the helix after the start, not only once
    turn = 2 * np.pi / sc["trajectory"]["a"]
    hit = {int(tk // turn) for tk in t[above & (t >= 1.0)]}
    assert hit >= set(range(int(1.0 // turn) + 1, int(t[-1] // turn)))
    # on the paper's helix the force is gravity's (the reason for the faster path)
    qp, qdp, qddp = joint_reference(robot, ld.Helix.paper(), t[::10])
    fp = np.array([m.inverse(a, b, c) for a, b, c in zip(qp, qdp, qddp)])
    gp = np.array([m.gravity(a) for a in qp])
    assert np.abs(fp - gp).max() < 0.1 and 4.1 < np.abs(fp).max() < 4.35


def test_saturation_matters_during_the_tracking(spec):
    """CTC on the scenario against the same path without the limit: the limit
    holds the force at +-5.7 N in more than 10 % of the samples after the
    first second, and the error there grows by more than 5x."""
    from lindelta.compare.run import build_run
    from lindelta.config import Experiment

    run = next(r for r in spec.runs if r.id == "ctc|saturation")
    sat = simulate(*build_run(run.experiment, None))
    cfg = dict(run.experiment.resolved)
    cfg["simulation"] = {k: v for k, v in cfg["simulation"].items() if k != "force_limit"}
    free = simulate(*build_run(Experiment.from_dict(cfg, source="no limit"), None))
    assert sat.complete and free.complete
    after = sat.t >= 1.0
    at_limit = (np.abs(sat.f[after]) >= 5.7 - 1e-9).any(axis=1).mean()
    assert at_limit > 0.10
    assert np.abs(sat.f).max() <= 5.7 + 1e-12
    rmse = [np.sqrt(np.mean(np.sum((r.p_ref - r.p)[r.t >= 1.0] ** 2, axis=1)))
            for r in (sat, free)]
    assert rmse[0] > 5 * rmse[1]


def simulate(plant, ctrl, traj, kw):
    return ld.simulate(plant, ctrl, traj, on_failure="return", **kw)


def readme_table():
    text = (ROOT / "README.md").read_text()
    sec = text.split("## Controllers side by side", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in sec.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in rows[0].strip("|").split("|")]
    cells = {}
    for ln in rows[2:]:
        c = [x.strip() for x in ln.strip("|").split("|")]
        cells[c[1]] = dict(zip(head[2:-1], c[2:-1]))
    return head, cells


def test_the_readme_table_is_what_the_example_gives(spec):
    head, cells = readme_table()
    assert head[2:-1] == list(spec.scenarios) and set(cells) == set(spec.controllers)
    assert spec.options["metrics"][0] == "rmse"          # the table compare prints first
    for rid in ("ctc|saturation", "adrc|saturation", "eso-pd|helix", "sliding-mode|noise",
                "pd-gravity|payload", "ctc|disturbance", "adrc|disturbance"):
        rec = evaluate(job(spec, rid))
        c, s = rid.split("|")
        want = _fmt(rec["metrics"]["rmse"] if rec["complete"] else float("nan"))
        assert cells[c][s] == want, (rid, cells[c][s], want)
