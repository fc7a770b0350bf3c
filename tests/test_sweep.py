"""Sweeps: expansion, validation, streaming to disk, resume, local and Dask workers.

Every sweep here is tiny (4-6 runs of 0.2 s on the rigid-rod plant) so the
file runs in seconds; the 1,000-run timing lives in benchmarks/.
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from lindelta.config import run_experiment
from lindelta.errors import ConfigError, LindeltaError, OutputError
from lindelta.io import OutputDir
from lindelta.experiments.metrics import run_metrics
from lindelta.sweep import load_sweep, read_runs, run_id, run_sweep

ROOT = Path(__file__).resolve().parents[1]

BASE = """
[base.controller]
type = "ctc"
kp = 1500.0
kv = 200.0
[base.plant]
type = "rigid-rod"
[base.simulation]
duration = 0.2
"""


def write(tmp_path: Path, body: str, name: str = "sweep.toml", base: str = BASE) -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(body) + base)
    return p


GRID = """
name = "tiny-grid"
[sweep]
mode = "grid"
[sweep.grid]
"controller.kp" = [800.0, 1500.0, 3000.0]
"controller.kv" = [100.0, 250.0]
"""

RANDOM = """
[sweep]
mode = "random"
samples = {n}
seed = {seed}
[sweep.set]
"controller.model_robot.m_load" = 0.0
[sweep.random]
"robot.m_load" = {{low = 0.0, high = 1.0}}
"controller.w" = {{values = [0.3, 0.5, 0.7]}}
"""


def lines(path: Path) -> list[dict]:
    return [json.loads(ln) for ln in path.read_text().splitlines()]


# --------------------------------------------------------------------------- #
# expansion
def test_grid_expansion_is_the_cartesian_product_in_a_stable_order(tmp_path):
    spec = load_sweep(write(tmp_path, GRID))
    runs = list(spec.runs())
    assert spec.n_runs == 6 and spec.shape == (3, 2)
    got = [(ov["controller.kp"], ov["controller.kv"]) for _, _, ov in runs]
    assert got == [(kp, kv) for kp in (800.0, 1500.0, 3000.0) for kv in (100.0, 250.0)]
    assert [i for i, _, _ in runs] == list(range(6))
    # ids: unique, index-prefixed, and the same from a second load of the file
    ids = [rid for _, rid, _ in runs]
    assert len(set(ids)) == 6 and all(rid.startswith(f"r{i:06d}-") for i, rid, _ in runs)
    assert ids == [rid for _, rid, _ in load_sweep(write(tmp_path, GRID, "again.toml")).runs()]
    # nested-table spelling of the same keys is the same sweep
    nested = GRID.replace('"controller.kp"', "controller.kp").replace('"controller.kv"',
                                                                     "controller.kv")
    assert load_sweep(write(tmp_path, nested, "nested.toml")).hash == spec.hash


def test_grid_range_table_is_an_inclusive_linspace(tmp_path):
    body = GRID.replace('[800.0, 1500.0, 3000.0]', '{low = 500.0, high = 2000.0, num = 4}')
    spec = load_sweep(write(tmp_path, body))
    kps = sorted({ov["controller.kp"] for _, _, ov in spec.runs()})
    assert kps == [500.0, 1000.0, 1500.0, 2000.0]
    body = GRID.replace('[800.0, 1500.0, 3000.0]',
                        '{low = 100.0, high = 10000.0, num = 3, scale = "log"}')
    spec = load_sweep(write(tmp_path, body, "log.toml"))
    kps = sorted({ov["controller.kp"] for _, _, ov in spec.runs()})
    assert kps[0] == 100.0 and kps[2] == 10000.0 and kps[1] == pytest.approx(1000.0, rel=1e-12)


def test_random_expansion_is_deterministic_under_its_seed(tmp_path):
    a = load_sweep(write(tmp_path, RANDOM.format(n=5, seed=7), "a.toml"))
    b = load_sweep(write(tmp_path, RANDOM.format(n=5, seed=7), "b.toml"))
    c = load_sweep(write(tmp_path, RANDOM.format(n=5, seed=8), "c.toml"))
    short = load_sweep(write(tmp_path, RANDOM.format(n=3, seed=7), "d.toml"))
    ra, rb, rc = list(a.runs()), list(b.runs()), list(c.runs())
    assert ra == rb and a.hash == b.hash
    assert [ov for *_, ov in ra] != [ov for *_, ov in rc] and a.hash != c.hash
    assert list(short.runs()) == ra[:3]  # more samples only add runs
    loads = [ov["robot.m_load"] for *_, ov in ra]
    assert all(0.0 <= m <= 1.0 for m in loads) and len(set(loads)) == 5
    assert {ov["controller.w"] for *_, ov in ra} <= {0.3, 0.5, 0.7}
    # the controller's model keeps m_load = 0 while the plant carries the draw
    exp = a.base.with_overrides(ra[0][2])
    assert exp.robot.m_load == pytest.approx(loads[0]) and exp.model_robot.m_load == 0.0


# --------------------------------------------------------------------------- #
# running, streaming, summaries
def test_sweep_streams_every_run_to_runs_jsonl_and_summarises(tmp_path):
    path = write(tmp_path, GRID)
    out = tmp_path / "out"
    s = run_sweep(path, out, workers=2, progress=False)
    assert (s.n_runs, s.n_computed, s.n_resumed, s.n_complete, s.n_failed) == (6, 6, 0, 6, 0)
    recs = lines(out / "runs.jsonl")
    spec = load_sweep(path)
    assert sorted(r["id"] for r in recs) == sorted(rid for _, rid, _ in spec.runs())
    assert all(r["complete"] and r["wall_s"] > 0 for r in recs)
    # a record holds the metrics of exactly that experiment, run directly here
    r = recs[-1]
    direct = run_metrics(run_experiment(spec.base.with_overrides(r["overrides"])))
    for ax in "xyz":
        assert r["metrics"]["rmse_m"][ax] == pytest.approx(direct["rmse_m"][ax], rel=1e-12)
    n = r["metrics"]["rmse_m"]
    assert r["metrics"]["rmse_norm_m"] == pytest.approx(math.sqrt(sum(v * v for v in
                                                                      n.values())), rel=1e-12)
    # the gains matter: different runs, different errors
    assert len({rr["metrics"]["rmse_m"]["y"] for rr in recs}) == 6
    # summary.csv: a header and one row per run, in index order
    rows = (out / "summary.csv").read_text().splitlines()
    assert rows[0].split(",")[:4] == ["id", "index", "controller.kp", "controller.kv"]
    assert [ln.split(",")[1] for ln in rows[1:]] == [str(i) for i in range(6)]
    md = (out / "summary.md").read_text()
    best = min(recs, key=lambda x: x["metrics"]["rmse_norm_m"])
    assert "| 1 | `" + best["id"] + "`" in md and s.best[0]["id"] == best["id"]
    from PIL import Image

    with Image.open(out / "heatmap_rmse.png") as im:
        assert im.size[0] > 800 and im.size[1] > 400
    assert not (out / "RUNNING").exists()
    sj = json.loads((out / "sweep.json").read_text())
    assert sj["spec_hash"] == spec.hash and sj["n_runs"] == 6
    assert sj["provenance"]["numpy"] == np.__version__
    assert sj["base"]["controller"]["kp"] == 1500.0


def test_sweep_records_are_results_run_entries_read_by_the_one_loader(tmp_path, capsys):
    """Each runs.jsonl line has the fields of a results.json run entry; its
    config reruns to the same metrics; load_run reads the sweep directory."""
    from lindelta.config import Experiment
    from lindelta.experiments.results import load_run, run_entry

    path = write(tmp_path, GRID)
    out = tmp_path / "out"
    run_sweep(path, out, workers=0, progress=False)
    recs = lines(out / "runs.jsonl")
    spec = load_sweep(path)
    res = run_experiment(spec.base.with_overrides(recs[0]["overrides"]))
    keys = set(run_entry(res, spec.base.resolved, None))
    for r in recs:
        assert keys <= set(r) and r["timeseries"] is None
        assert r["engine"] == "compiled" and r["simulation"]["control_rate_hz"] == 1000.0
    again = run_experiment(Experiment.from_dict(recs[2]["config"], source="rerun"))
    assert run_metrics(again)["rmse_m"] == pytest.approx(recs[2]["metrics"]["rmse_m"],
                                                          rel=1e-12)
    rd = load_run(out)
    assert rd.kind == "sweep" and rd.complete and set(rd.runs) == {r["id"] for r in recs}
    run = rd.run(recs[2]["id"])
    assert run.config["controller"]["kp"] == recs[2]["overrides"]["controller.kp"]
    assert run.labels()["plant"] == "rigid-rod"
    with pytest.raises(OutputError, match="kept no time series.*lindelta simulate"):
        run.load()
    # the commands that draw a run's time series say what a sweep keeps instead
    from lindelta.cli import main
    capsys.readouterr()
    for argv in (["animate", str(out), "--out", str(tmp_path / "a.gif")], ["plot", str(out)],
                 ["view", str(out)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "is a sweep" in err and "lindelta simulate" in err and "Traceback" not in err
    assert not (tmp_path / "a.gif").exists()
    # a sweep cut short reads as incomplete, with what is missing
    txt = (out / "runs.jsonl").read_text().splitlines(keepends=True)
    (out / "runs.jsonl").write_text("".join(txt[:4]) + txt[4][:20])
    rd = load_run(out)
    assert not rd.complete and len(rd.runs) == 4 and "4 of 6 runs" in rd.doc["message"]


def test_one_key_or_random_sweep_has_no_heatmap(tmp_path):
    s = run_sweep(write(tmp_path, RANDOM.format(n=4, seed=1)), tmp_path / "o", workers=0,
                  progress=False)
    assert s.n_complete == 4 and "heatmap_rmse.png" not in s.files
    assert not (tmp_path / "o" / "heatmap_rmse.png").exists()


def test_a_run_that_stops_early_is_recorded_not_fatal(tmp_path):
    # a force limit of 1 N cannot hold the robot against gravity: the platform
    # falls out of the workspace and the run stops early
    body = """
    [sweep]
    mode = "grid"
    [sweep.grid]
    "simulation.force_limit" = [1.0, 1000.0]
    """
    base = BASE.replace("duration = 0.2", "duration = 1.0")
    s = run_sweep(write(tmp_path, body, base=base), tmp_path / "o", workers=0, progress=False)
    recs = {r["overrides"]["simulation.force_limit"]: r for r in lines(tmp_path / "o" /
                                                                       "runs.jsonl")}
    assert (s.n_runs, s.n_complete, s.n_failed) == (2, 1, 1)
    assert recs[1000.0]["complete"] and not recs[1.0]["complete"]
    assert "tracking error" in recs[1.0]["message"]
    # the samples up to the failure are measured, and the run is not ranked
    assert recs[1.0]["metrics"]["n_samples"] < 1001
    assert s.best[0]["overrides"]["simulation.force_limit"] == 1000.0
    md = (tmp_path / "o" / "summary.md").read_text()
    assert "Failed runs: stopped early, ended incomplete or refused (1;" in md
    assert recs[1.0]["id"] in md


# --------------------------------------------------------------------------- #
# interruption and resume
def test_interrupted_sweep_resumes_without_redoing_or_losing_runs(tmp_path):
    path = write(tmp_path, GRID)
    out = tmp_path / "out"
    run_sweep(path, out, workers=0, progress=False, batch_size=1)
    rj = out / "runs.jsonl"
    full = rj.read_bytes().splitlines(keepends=True)
    assert len(full) == 6
    k = 2
    kept = b"".join(full[:k])
    rj.write_bytes(kept + full[k][: len(full[k]) // 2])  # torn: a line cut mid-way
    OutputDir(out, force=True).start()  # as a killed sweep leaves it: marked running
    (out / "summary.csv").unlink()

    s = run_sweep(path, out, workers=0, progress=False)
    assert (s.n_resumed, s.n_computed) == (k, 6 - k)
    after = rj.read_bytes()
    assert after.startswith(kept)  # finished runs untouched
    new = [json.loads(ln) for ln in after[len(kept):].splitlines()]
    old_ids = {json.loads(ln)["id"] for ln in full[:k]}
    all_ids = {json.loads(ln)["id"] for ln in full}
    assert len(new) == 6 - k and {r["id"] for r in new} == all_ids - old_ids  # only the missing
    assert len(lines(rj)) == 6  # the torn fragment is gone, every line parses
    assert len((out / "summary.csv").read_text().splitlines()) == 1 + 6
    assert not (out / "RUNNING").exists()
    # the recomputed runs give the numbers of the first pass
    first = {json.loads(ln)["id"]: json.loads(ln) for ln in full}
    for r in new:
        assert r["metrics"]["rmse_m"] == pytest.approx(first[r["id"]]["metrics"]["rmse_m"],
                                                       rel=1e-12)
    # running a finished sweep again computes nothing; force recomputes it all
    again = run_sweep(path, out, workers=0, progress=False)
    assert (again.n_resumed, again.n_computed) == (6, 0) and len(lines(rj)) == 6
    forced = run_sweep(path, out, workers=0, progress=False, force=True)
    assert (forced.n_resumed, forced.n_computed) == (0, 6) and len(lines(rj)) == 6


def test_results_are_on_disk_before_the_sweep_ends(tmp_path, monkeypatch):
    import lindelta.sweep.run as S

    real = S.run_one
    calls = []

    def flaky(base, item):
        if len(calls) == 4:
            raise KeyboardInterrupt  # the user presses Ctrl-C during the third batch
        calls.append(item[0])
        return real(base, item)

    monkeypatch.setattr(S, "run_one", flaky)
    path = write(tmp_path, GRID)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(path, out, workers=0, progress=False, batch_size=2)
    assert [r["index"] for r in lines(out / "runs.jsonl")] == [0, 1, 2, 3]
    assert (out / "RUNNING").exists() and not (out / "summary.csv").exists()
    seen = []
    monkeypatch.setattr(S, "run_one", lambda b, item: seen.append(item[0]) or real(b, item))
    s = run_sweep(path, out, workers=0, progress=False, batch_size=2)
    assert seen == [4, 5] and (s.n_resumed, s.n_computed) == (4, 2)


def test_a_changed_sweep_is_refused_for_resume_and_force_starts_over(tmp_path):
    out = tmp_path / "out"
    run_sweep(write(tmp_path, GRID), out, workers=0, progress=False)
    (out / "notes.txt").write_text("mine")
    changed = write(tmp_path, GRID.replace("3000.0", "2500.0"), "changed.toml")
    with pytest.raises(OutputError, match="different sweep"):
        run_sweep(changed, out, workers=0, progress=False)
    base_changed = write(tmp_path, GRID, "b.toml", base=BASE.replace("0.2", "0.3"))
    with pytest.raises(OutputError, match="different sweep"):
        run_sweep(base_changed, out, workers=0, progress=False)
    assert len(lines(out / "runs.jsonl")) == 6  # nothing was touched
    # a cosmetic change (name, description) is the same sweep: resumed
    cosmetic = write(tmp_path, GRID.replace('"tiny-grid"', '"renamed"\ndescription = "x"'),
                     "c.toml")
    assert run_sweep(cosmetic, out, workers=0, progress=False).n_computed == 0
    s = run_sweep(changed, out, workers=0, progress=False, force=True)
    assert (s.n_resumed, s.n_computed) == (0, 6)
    recs = lines(out / "runs.jsonl")
    assert len(recs) == 6 and {r["overrides"]["controller.kp"] for r in recs} == \
        {800.0, 1500.0, 2500.0}
    assert (out / "notes.txt").read_text() == "mine"  # never delete what lindelta did not write


def test_a_directory_with_other_files_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "data.csv").write_text("1,2\n")
    with pytest.raises(OutputError, match="not empty"):
        run_sweep(write(tmp_path, GRID), out, workers=0, progress=False)
    assert (out / "data.csv").read_text() == "1,2\n"
    # with force lindelta writes beside them, but never over a file it did not write,
    # and it says so before running anything
    (out / "summary.md").write_text("my notes")
    with pytest.raises(OutputError, match="summary.md.*did not write"):
        run_sweep(write(tmp_path, GRID), out, workers=0, progress=False, force=True)
    assert (out / "summary.md").read_text() == "my notes" and not (out / "runs.jsonl").exists()
    (out / "summary.md").unlink()
    s = run_sweep(write(tmp_path, GRID), out, workers=0, progress=False, force=True)
    assert s.n_complete == 6 and (out / "data.csv").read_text() == "1,2\n"


# --------------------------------------------------------------------------- #
# Dask
def test_dask_cluster_on_loopback_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    path = write(tmp_path, RANDOM.format(n=5, seed=3))
    local = run_sweep(path, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = run_sweep(path, tmp_path / "dask", workers=None, progress=False,
                         scheduler=cluster.scheduler_address)
    assert dask.n_computed == local.n_computed == 5 and dask.n_complete == 5
    a = {r["id"]: r for r in lines(tmp_path / "local" / "runs.jsonl")}
    b = {r["id"]: r for r in lines(tmp_path / "dask" / "runs.jsonl")}
    assert a.keys() == b.keys()
    for rid in a:
        ma, mb = a[rid]["metrics"], b[rid]["metrics"]
        for ax in "xyz":
            assert mb["rmse_m"][ax] == pytest.approx(ma["rmse_m"][ax], rel=1e-12, abs=0)
        assert mb["max_abs_force_n"] == pytest.approx(ma["max_abs_force_n"], rel=1e-12)


# --------------------------------------------------------------------------- #
# bad sweep files
BAD = [
    ("bse = 'x.toml'\n" + GRID, "did you mean 'base'"),
    (GRID.replace('mode = "grid"', 'mode = "gird"'), r"\[sweep\] mode.*did you mean 'grid'"),
    (GRID.replace('mode = "grid"', 'mode = "grid"\nsample = 3'), "did you mean 'samples'"),
    (GRID.replace("controller.kv", "controller.kvv"), r"controller\.kvv.*did you mean 'kv'"),
    (GRID.replace("controller.kv", "contrller.kv"), r"contrller\.kv.*unknown table"),
    (GRID.replace("[100.0, 250.0]", "[]"), r"controller\.kv.*non-empty list"),
    (GRID.replace("[100.0, 250.0]", "[100.0, 100.0]"), r"controller\.kv.*given twice"),
    (GRID.replace("[100.0, 250.0]", "[100.0, nan]"), r"controller\.kv.*finite"),
    (GRID.replace("[100.0, 250.0]", "[100.0, 1979-05-27]"), r"controller\.kv.*element 1 \(date"),
    (GRID.replace("[sweep.grid]", '[sweep.set]\n"controller.w" = inf\n[sweep.grid]'),
     r"\[sweep\.set\] controller\.w.*finite"),
    (GRID.replace("[100.0, 250.0]", "{low = 300.0, high = 100.0, num = 3}"),
     r"controller\.kv.*low must be < high"),
    (GRID.replace("[100.0, 250.0]", "{low = 100.0, high = 300.0, num = 1}"),
     r"controller\.kv\.num.*integer >= 2"),
    (GRID.replace("[100.0, 250.0]", "{low = 100.0, hihg = 300.0, num = 3}"),
     r"controller\.kv\.hihg.*did you mean 'high'"),
    (GRID.replace("[100.0, 250.0]", "[100.0, -5.0]"),
     r"run 1 .*controller\.kv = -5\.0.*positive definite"),
    (GRID.replace("[100.0, 250.0]", '{low = 0.0, high = 300.0, num = 3, scale = "log"}'),
     r"controller\.kv\.low.*> 0 for scale = 'log'"),
    (GRID.replace("[100.0, 250.0]", '{low = 1.0, high = 300.0, num = 3, scale = "lg"}'),
     r"controller\.kv\.scale.*must be one of 'linear', 'log'.*did you mean 'log'"),
    (RANDOM.format(n=3, seed=1).replace("seed = 1\n", ""), r"\[sweep\] seed.*missing"),
    (RANDOM.format(n=0, seed=1), r"\[sweep\] samples.*integer >= 1"),
    (RANDOM.format(n=3, seed=1).replace("low = 0.0, high = 1.0", "low = 1.0, high = 1.0"),
     r"robot\.m_load.*low must be < high"),
    (RANDOM.format(n=6, seed=1).replace("{values = [0.3, 0.5, 0.7]}", "{low = 0.5, high = 1.5}"),
     r"run \d+ .*controller\.w = 1\.\d+.*\[controller\] w: must be in \[0, 1\]"),
    (GRID.replace("[sweep.grid]", "[sweep.random]"), r"\[sweep\] random: applies only to mode"),
    (GRID.split("[sweep.grid]")[0], r"\[sweep\.grid\]: missing required table"),
]


@pytest.mark.parametrize("body, match", BAD)
def test_bad_sweep_files_raise_config_error_naming_file_and_key(tmp_path, body, match):
    path = write(tmp_path, body)
    with pytest.raises(ConfigError, match=match) as info:
        run_sweep(path, tmp_path / "out", workers=0, progress=False)
    assert str(path) in str(info.value)
    assert not (tmp_path / "out").exists()  # refused before anything ran or was written


def test_missing_base_file_not_toml_and_missing_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('base = "nope.toml"\n' + GRID)
    with pytest.raises(ConfigError, match=r"s\.toml: base = 'nope\.toml'.*does not exist"):
        load_sweep(p)
    p.write_text("[sweep\nmode = ")
    with pytest.raises(ConfigError, match="not a valid TOML"):
        load_sweep(p)
    with pytest.raises(ConfigError, match="does not exist"):
        load_sweep(tmp_path / "missing.toml")


def test_examples_load_and_validate():
    gains = load_sweep(ROOT / "examples" / "sweep_gains.toml")
    assert gains.n_runs == 1000 and gains.shape == (40, 25)
    assert gains.base.plant_type == "rigid-rod" and gains.base.resolved["simulation"][
        "duration"] == 10.0
    kps = [a.values for a in gains.axes if a.key == "controller.kp"][0]
    assert min(kps) <= 1500.0 <= max(kps)  # the paper's gains lie inside the grid
    pay = load_sweep(ROOT / "examples" / "sweep_payload.toml")
    exp = pay.base.with_overrides(pay.overrides_at(0))
    assert exp.model_robot.m_load == 0.0 and 0.0 <= exp.robot.m_load <= 1.0


def test_read_runs_ignores_lines_of_other_runs(tmp_path):
    spec = load_sweep(write(tmp_path, GRID))
    i, rid, ov = next(spec.runs())
    rj = tmp_path / "runs.jsonl"
    good = {"id": rid, "index": i, "overrides": ov, "metrics": None}
    forged = {"id": run_id(1, {"controller.kp": 1.0}), "index": 1,
              "overrides": {"controller.kp": 1.0}}
    rj.write_text(json.dumps(good) + "\n" + json.dumps(forged) + "\nnot json\n")
    offsets, torn = read_runs(rj, spec)
    assert torn == 0 and offsets[0] == 0 and (offsets[1:] < 0).all()
    assert np.count_nonzero(offsets >= 0) == 1


def test_sweep_finds_the_ise_optimal_damping_of_the_error_dynamics(tmp_path):
    """Physics through the whole pipeline: CTC makes the joint error obey
    e'' + Kv e' + Kp e = 0. For an initial position error e0 at rest (Y starts
    25 mm off with zero velocity error) the integral of e^2 is
    e0^2 (1 + 4 zeta^2) / (4 zeta omega_n), least at zeta = 1/2, i.e.
    Kv = sqrt(Kp). The sweep over Kv must rank that run best in Y."""
    body = """
    [sweep]
    mode = "grid"
    [sweep.grid]
    "controller.kv" = [40.0, 70.0, 100.0, 140.0, 250.0]
    """
    base = BASE.replace("kp = 1500.0", "kp = 10000.0").replace("0.2", "0.3")
    run_sweep(write(tmp_path, body, base=base), tmp_path / "o", workers=0, progress=False)
    recs = lines(tmp_path / "o" / "runs.jsonl")
    y = {r["overrides"]["controller.kv"]: r["metrics"]["rmse_m"]["y"] for r in recs}
    assert min(y, key=y.get) == 100.0
    # and the ranking follows (1 + 4 zeta^2) / zeta on both sides of the optimum
    assert y[70.0] > y[100.0] < y[140.0] and y[40.0] > y[70.0] and y[250.0] > y[140.0]


# --------------------------------------------------------------------------- #
def test_message_and_json_helpers_have_one_home():
    """config, sweep and the CLI use the helpers of lindelta._util; none keeps a copy."""
    import inspect

    from lindelta import _util, cli, config
    from lindelta.sweep import executors, journal, report, run, spec

    from lindelta import schema

    assert config._show is _util.show and spec._show is _util.show
    assert schema.is_real is _util.is_real  # (the sweep file's numbers: schema checks)
    assert report._is_real is _util.is_real
    assert config._suggest is _util.suggest
    for mod in (config, cli, spec, journal, executors, report, run):
        src = inspect.getsource(mod)
        for name in ("_show", "_is_real", "_jsonable"):
            assert f"def {name}(" not in src, (mod.__name__, name)
        assert "difflib.get_close_matches(str(name)" not in src, mod.__name__
        assert "isinstance(obj, np.generic)" not in src and "np.generic" not in src, mod.__name__


def test_jsonable_policies():
    from lindelta._util import NotJSONError, jsonable, show, suggest

    x = {1: (np.float64(0.5), np.int64(3), np.bool_(True)), "a": np.arange(3),
         "n": [math.nan, -math.inf], "s": "x", "z": None}
    kept = jsonable(x)
    assert kept["1"] == [0.5, 3, True] and type(kept["1"][1]) is int
    assert type(kept["1"][2]) is bool and kept["a"] == [0, 1, 2]
    assert math.isnan(kept["n"][0]) and kept["n"][1] == -math.inf
    assert jsonable(x, nonfinite="none")["n"] == [None, None]
    with pytest.raises(NotJSONError, match="non-finite"):
        jsonable(x, nonfinite="raise")
    obj = object()
    assert jsonable([obj]) == [repr(obj)]
    assert jsonable([obj], unknown="keep")[0] is obj
    with pytest.raises(NotJSONError, match="object"):
        jsonable({"k": obj}, unknown="raise")
    json.dumps(jsonable(x, nonfinite="none"), allow_nan=False)  # strict JSON
    # messages: nan/inf spelt plainly, also for numpy floats; long values cut
    assert show(np.float64("nan")) == "nan" and show(-math.inf) == "-inf"
    assert len(show("x" * 300)) == 80
    assert suggest("m_lod", ["m_load", "m_p"]) == "; did you mean 'm_load'?"
    assert suggest("ZZZ", ["m_load"]) == "" and suggest("ZZZ", ["m_load"], none=";") == ";"
    assert suggest("M_LOAD_X", ["m_load_x"]) == "; did you mean 'm_load_x'?"


def test_sweep_messages_use_the_shared_helpers(tmp_path):
    """A NaN value is spelt 'nan' and an unknown key gets the nearest one."""
    path = write(tmp_path, """
        [sweep]
        mode = "grid"
        [sweep.grid]
        "controller.kv" = {low = 1.0, high = 300.0, num = 3, sclae = "log"}
        """)
    with pytest.raises(ConfigError, match=r"controller\.kv\.sclae.*did you mean 'scale'"):
        load_sweep(path)
    path = write(tmp_path, """
        [sweep]
        mode = "grid"
        [sweep.grid]
        "controller.kv" = [100.0, nan]
        """, name="nan.toml")
    with pytest.raises(ConfigError, match=r"controller\.kv.*element 1 must be finite, got nan"):
        load_sweep(path)


# --------------------------------------------------------------------------- #
# run counts: exact, and checked against MAX_RUNS before anything is allocated
def test_four_axes_of_65536_values_are_refused_not_wrapped_to_zero(tmp_path):
    """65536^4 = 2^64 runs wrapped to 0 in int64; the exact count is refused."""
    body = "[sweep]\nmode = \"grid\"\n[sweep.grid]\n" + "".join(
        f'"{k}" = {{low = 1.0, high = 2.0, num = 65536}}\n'
        for k in ("controller.kp", "controller.kv", "robot.m_load", "robot.m_p"))
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as ei:
        load_sweep(path)
    msg = str(ei.value)
    assert str(path) in msg and "[sweep.grid]" in msg and "controller.kp (65536)" in msg
    assert "more than the limit of 1000000" in msg
    # refused as soon as the product passes the limit: at the second axis already
    assert f"{65536 ** 2} runs" in msg


@pytest.mark.parametrize("num", [100_000_000_000, 10 ** 30, 1_000_001])
def test_a_huge_num_is_refused_before_any_allocation(tmp_path, num):
    import tracemalloc

    path = write(tmp_path, f"""
        [sweep]
        mode = "grid"
        [sweep.grid]
        "controller.kp" = {{low = 1.0, high = 2.0, num = {num}}}
        """)
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=r"\[sweep\.grid\] controller\.kp\.num: "
                                              rf"{num} values is more than the limit") as ei:
            load_sweep(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(path) in str(ei.value)
    assert peak < 20e6  # bytes: no array of num values was made (8 MB per million)


@pytest.mark.parametrize("samples", [10 ** 20, 2 ** 63, 1_000_001])
def test_huge_samples_are_refused_naming_the_key(tmp_path, samples):
    path = write(tmp_path, RANDOM.format(n=samples, seed=1))
    with pytest.raises(ConfigError, match=rf"\[sweep\] samples: {samples} samples is more "
                                          r"than the limit of 1000000") as ei:
        load_sweep(path)
    assert str(path) in str(ei.value)


def test_the_run_limit_is_inclusive_and_counts_are_exact():
    import tomllib

    from lindelta.sweep import MAX_RUNS, Axis, SweepSpec, sweep_from_dict

    base = tomllib.loads(BASE)["base"]

    def grid(*nums):
        return {"base": base, "sweep": {"mode": "grid", "grid": {
            k: {"low": 1.0, "high": 2.0, "num": n}
            for k, n in zip(("controller.kp", "controller.kv", "robot.m_load"), nums)}}}

    assert MAX_RUNS == 1_000_000
    assert sweep_from_dict(grid(1000, 1000), validate_runs=False).n_runs == MAX_RUNS
    assert sweep_from_dict(grid(MAX_RUNS), validate_runs=False).n_runs == MAX_RUNS
    with pytest.raises(ConfigError, match=r"<sweep>: \[sweep\.grid\]: controller\.kp \(1000\) x "
                                          r"controller\.kv \(1001\) = 1001000 runs"):
        sweep_from_dict(grid(1000, 1001), validate_runs=False)
    with pytest.raises(ConfigError, match=r"controller\.kv \(2\) x robot\.m_load \(2\) = "
                                          r"2000000 runs is more than the limit"):
        sweep_from_dict(grid(500_000, 2, 2), validate_runs=False)
    rnd = {"base": base, "sweep": {"mode": "random", "samples": MAX_RUNS, "seed": 3,
                                   "random": {"controller.kp": {"low": 1.0, "high": 2.0}}}}
    assert sweep_from_dict(rnd, validate_runs=False).n_runs == MAX_RUNS
    # a literal list longer than the limit is refused by length, naming the key
    lst = {"base": base, "sweep": {"mode": "grid",
                                   "grid": {"controller.kp": [1.0] * (MAX_RUNS + 1)}}}
    with pytest.raises(ConfigError, match=r"\[sweep\.grid\] controller\.kp: 1000001 values"):
        sweep_from_dict(lst, validate_runs=False)
    # n_runs is the exact product in Python ints (int64 wrapped 2^64 to 0 and
    # raised OverflowError beyond it)
    spec = sweep_from_dict(grid(3), validate_runs=False)
    big = SweepSpec(source="x", base=spec.base, mode="random", axes=spec.axes,
                    samples=2 ** 64, seed=0)
    assert big.n_runs == 2 ** 64 and type(big.n_runs) is int
    assert SweepSpec(source="x", base=spec.base, mode="random", axes=spec.axes,
                     samples=10 ** 20, seed=0).n_runs == 10 ** 20
    three = Axis("controller.kp", "list", (1.0, 2.0, 3.0))
    assert SweepSpec(source="x", base=spec.base, mode="grid",
                     axes=(three, three, three)).n_runs == 27


def test_sweep_uses_the_shared_helpers_without_wrappers():
    """No thin wrappers of lindelta._util in sweep, no difflib outside _util."""
    import inspect

    from lindelta import _util, cli, config
    from lindelta.sweep import executors, journal, report, run, spec

    sweep_modules = (spec, journal, executors, report, run)
    for name in ("_suggest", "_plain", "_json_safe", "_strip_source"):
        assert not any(hasattr(m, name) for m in sweep_modules), name
    for mod in (config, cli) + sweep_modules:
        assert "difflib" not in inspect.getsource(mod), mod.__name__
    assert spec.nearest is _util.nearest and config._nearest is _util.nearest
    assert _util.nearest("gird", ("grid", "random")) == "grid"
    assert _util.nearest("RANDOM", ("grid", "random")) == "random"
    assert _util.nearest("zzz", ("grid", "random")) is None
    assert _util.nearest("contrller", ["robot", "controller"]) == "controller"


# --------------------------------------------------------------------------- #
# issue 13: reliability of sweeps
def test_every_invocation_keeps_its_provenance_and_runs_name_theirs(tmp_path, monkeypatch):
    """Issue 13.6: resuming keeps the history; each run names its invocation."""
    import lindelta.sweep.run as S

    real = S.run_one
    calls = []

    def interrupted(base, item):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(item[0])
        return real(base, item)

    path = write(tmp_path, GRID)
    out = tmp_path / "out"
    monkeypatch.setattr(S, "run_one", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(path, out, workers=0, progress=False, batch_size=1)
    first = json.loads((out / "sweep.json").read_text())
    monkeypatch.setattr(S, "run_one", real)
    s = run_sweep(path, out, workers=0, progress=False)
    again = run_sweep(path, out, workers=0, progress=False)  # nothing left to do
    sj = json.loads((out / "sweep.json").read_text())
    inv = sj["invocations"]
    assert [i["outcome"] for i in inv] == ["interrupted", "complete", "complete"]
    assert [i["n_computed"] for i in inv] == [2, 4, 0]
    assert [i["n_found_finished"] for i in inv] == [0, 2, 6]
    assert inv[0]["started_utc"] == first["invocations"][0]["started_utc"] == sj["created_utc"]
    assert inv[0]["provenance"]["numpy"] == np.__version__ and inv[1]["pid"] > 0
    assert all(i["finished_utc"] >= i["started_utc"] for i in inv)
    assert (s.invocation, again.invocation) == (1, 2)
    by_inv = {}
    for r in lines(out / "runs.jsonl"):
        by_inv.setdefault(r["invocation"], []).append(r["index"])
    assert by_inv == {0: [0, 1], 1: [2, 3, 4, 5]}
    # --force starts the sweep, and its history, over
    run_sweep(path, out, workers=0, progress=False, force=True)
    inv = json.loads((out / "sweep.json").read_text())["invocations"]
    assert len(inv) == 1 and inv[0]["forced"] and inv[0]["n_computed"] == 6


def test_runs_that_end_incomplete_count_as_failed_not_as_data(tmp_path, monkeypatch):
    """Issue 13.7 (last line): a run that returns ``complete: false`` (a joint
    limit, a workspace exit, a tracking bound) is failed: not ranked, not in
    the spread or the heat map, listed with its cause."""
    import lindelta.config as C

    real = C.run_experiment

    def limited(exp, on_failure="raise"):
        res = real(exp, on_failure=on_failure)
        if exp.resolved["controller"]["kp"] == 800.0:
            res.complete = False
            res.message = "joint 2 limit active at t = 0.05 s"
        return res

    monkeypatch.setattr(C, "run_experiment", limited)
    s = run_sweep(write(tmp_path, GRID), tmp_path / "o", workers=0, progress=False)
    assert (s.n_complete, s.n_failed) == (4, 2)
    assert all(b["overrides"]["controller.kp"] != 800.0 for b in s.best)
    md = (tmp_path / "o" / "summary.md").read_text()
    assert "complete 4; failed (stopped early, ended incomplete or refused) 2" in md
    assert md.count("joint 2 limit active at t = 0.05 s") == 2
    import csv

    rows = list(csv.DictReader(open(tmp_path / "o" / "summary.csv", newline="")))
    assert [r["complete"] for r in rows] == ["false", "false"] + ["true"] * 4
    from lindelta.sweep.report import is_complete

    assert not is_complete({"complete": True, "metrics": {"complete": False}})
    assert not is_complete({"complete": "yes"}) and is_complete({"complete": True})


def test_summary_csv_round_trips_through_the_csv_module(tmp_path, monkeypatch):
    """Messages with commas, quotes and newlines survive (standard library csv)."""
    import csv

    import lindelta.config as C

    real = C.run_experiment
    msg = 'stopped: "a, b"\nsecond line'

    def odd(exp, on_failure="raise"):
        res = real(exp, on_failure=on_failure)
        res.complete, res.message = False, msg
        return res

    monkeypatch.setattr(C, "run_experiment", odd)
    run_sweep(write(tmp_path, GRID), tmp_path / "o", workers=0, progress=False)
    rows = list(csv.DictReader(open(tmp_path / "o" / "summary.csv", newline="")))
    assert len(rows) == 6 and all(r["message"] == msg for r in rows)
    assert [float(r["controller.kp"]) for r in rows] == [800.0, 800.0, 1500.0, 1500.0,
                                                         3000.0, 3000.0]


@pytest.mark.parametrize("leaf", ["{low = -1e308, high = 1e308, num = 3}",
                                  "{low = -1.7e308, high = 1.7e308, num = 5, scale = 'linear'}"])
def test_a_range_wider_than_a_double_is_refused_without_nan(tmp_path, leaf):
    """Issue 13.18 (fourth bullet): no RuntimeWarning, no 'got nan'."""
    import warnings

    grid = GRID.replace("[100.0, 250.0]", leaf)
    rnd = RANDOM.format(n=3, seed=1).replace("{low = 0.0, high = 1.0}",
                                             leaf.replace(", num = 3", "").replace(
                                                 ", num = 5, scale = 'linear'", ""))
    for body, table in ((grid, r"\[sweep\.grid\] controller\.kv"),
                        (rnd, r"\[sweep\.random\] robot\.m_load")):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises(ConfigError, match=table + r": the range from low = -1\.?7?e\+308 "
                                                  r"to high = 1\.?7?e\+308 is wider than the "
                                                  r"largest double") as ei:
                load_sweep(write(tmp_path, body))
        assert "nan" not in str(ei.value)
        assert ei.value.table == table.split(r"\]")[0][2:].replace("\\", "")
        assert ei.value.key == table.split("] ")[1].replace("\\", "")


def test_schema_errors_are_reported_from_their_fields_not_their_text(tmp_path, monkeypatch):
    """The experiment schema's ConfigError fields (table, key, reason) make the
    sweep's message; the schema's message text is not parsed."""
    import lindelta.config as C
    from lindelta.errors import ConfigError as CE

    real = C.Experiment.with_overrides

    def fielded(self, overrides, source=None):
        if overrides.get("controller.kv") == 250.0:
            raise CE("text that is not parsed", source="elsewhere", table="controller",
                     key="kv", reason="must be below 200 (a made-up bound)")
        return real(self, overrides, source=source)

    monkeypatch.setattr(C.Experiment, "with_overrides", fielded)
    path = write(tmp_path, GRID)
    with pytest.raises(ConfigError) as ei:
        load_sweep(path)
    e = ei.value
    assert str(e) == (f"{path}: [sweep.grid] run 1 (controller.kp = 800.0, controller.kv = "
                      f"250.0) is not a valid experiment: [controller] kv: must be below 200 "
                      f"(a made-up bound)")
    assert (e.source, e.table) == (str(path), "sweep.grid") and "text that is not" not in str(e)


def test_tls_and_ucx_scheduler_addresses_get_a_clear_message(tmp_path, capsys):
    """Issue 13.14: no TypeError traceback; bad input (exit 2); nothing written."""
    from lindelta.cli import main

    path = write(tmp_path, GRID)
    for addr, why in (("tls://127.0.0.1:8786", "tls:// needs certificates"),
                      ("ucx://127.0.0.1:8786", "ucx:// needs the UCX transport")):
        assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                     addr]) == 2
        err = capsys.readouterr().err
        assert f"--scheduler '{addr}': lindelta connects to a Dask scheduler over tcp:// only " \
               f"({why}" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_missing_dask_names_the_extra(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *a, **k):
        if name.startswith(("dask", "distributed")):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    from lindelta.errors import LindeltaError

    with pytest.raises(LindeltaError, match=r'--scheduler needs Dask, which is not installed: '
                                            r'pip install "lindelta\[cluster\]"'):
        run_sweep(write(tmp_path, GRID), tmp_path / "o", scheduler="tcp://127.0.0.1:1",
                  progress=False)
    assert not (tmp_path / "o").exists()


def test_a_scheduler_without_workers_stops_after_the_timeout(tmp_path, capsys):
    """Issue 13.8: a stated, configurable wait, then exit 1 with a message;
    the output directory is not even claimed."""
    import time

    distributed = pytest.importorskip("dask.distributed")
    from lindelta.cli import main

    path = write(tmp_path, GRID)
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        t0 = time.monotonic()
        rc = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                   cluster.scheduler_address, "--worker-timeout", "1.5"])
        waited = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 1 and 1.5 <= waited < 15, (rc, waited, err)
    assert f"no Dask worker joined the scheduler at {cluster.scheduler_address} within 1.5 s " \
           "(the worker timeout, --worker-timeout); nothing was run" in err
    assert not (tmp_path / "o").exists()


# executors: generic jobs; their failure paths
def _job_pid_then_sleep(seconds):
    import os
    import time

    time.sleep(seconds)
    return {"pid": os.getpid()}


def test_the_generic_executor_streams_and_resumes_through_a_journal(tmp_path):
    from lindelta.sweep.executors import make_executor, run_journaled, stream

    jobs = [("a", 1.0), ("b", 2.0), ("c", 3.0), ("d", 4.0)]
    with make_executor(workers=0) as ex:
        got = dict(stream(_square, jobs, ex, progress=False))
    assert {j[0]: r["y"] for j, r in got.items()} == {"a": 1.0, "b": 4.0, "c": 9.0, "d": 16.0}
    j = tmp_path / "jobs.jsonl"
    with make_executor(workers=2) as ex:
        first = [r for _, r in run_journaled(_square, jobs[:2], j, ex, key=lambda x: x[0],
                                             progress=False, extra={"invocation": 0})]
        second = [r for _, r in run_journaled(_square, jobs, j, ex, key=lambda x: x[0],
                                              progress=False)]
    assert sorted(r["id"] for r in first) == ["a", "b"] and first[0]["invocation"] == 0
    assert sorted(r["id"] for r in second) == ["c", "d"]  # the finished ones are skipped
    recs = lines(j)
    assert sorted(r["id"] for r in recs) == ["a", "b", "c", "d"]
    assert {r["id"]: r["y"] for r in recs} == {"a": 1.0, "b": 4.0, "c": 9.0, "d": 16.0}


def _square(job):
    return {"y": job[1] ** 2}


def _kill_own_worker(job):
    import os
    import signal

    if job == "die":
        os.kill(os.getpid(), signal.SIGKILL)
    return {"job": job}


def test_a_dead_local_worker_is_exit_1_saying_what_happened(tmp_path, monkeypatch, capsys):
    """Issue 13.14 (last point): not 'bad input' (2) but exit 1, naming the worker."""
    import lindelta.sweep
    from lindelta.cli import main
    from lindelta.errors import SimulationError
    from lindelta.sweep.executors import ExecutionError, make_executor, stream

    assert issubclass(ExecutionError, SimulationError)  # the CLI's exit 1

    def dying_sweep(*args, **kwargs):
        with make_executor(workers=1) as ex:
            list(stream(_kill_own_worker, ["ok", "die"], ex, batch_size=1, progress=False))

    monkeypatch.setattr(lindelta.sweep, "run_sweep", dying_sweep)
    assert main(["sweep", str(write(tmp_path, GRID)), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "lindelta: error: worker process pid" in err and "(killed by signal SIGKILL) died" \
        in err and "run the same command again to resume" in err and "Traceback" not in err


def test_killing_the_parent_kills_the_local_workers(tmp_path):
    """Issue 13.9: workers die with their parent (parent-death signal)."""
    import signal
    import subprocess
    import sys
    import time

    import contextlib

    psutil = pytest.importorskip("psutil")
    script = ("import time\n"
              "from lindelta.sweep.executors import LocalPool, stream\n"
              "with LocalPool(2) as ex:\n"
              "    for _ in stream(time.sleep, [0.01, 0.01, 60, 60], ex, batch_size=1,\n"
              "                    progress=False):\n"
              "        print('done', flush=True)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "done"
        assert proc.stdout.readline().strip() == "done"
        workers = [c for c in psutil.Process(proc.pid).children()
                   if "resource_tracker" not in " ".join(c.cmdline())]
        assert len(workers) == 2
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        gone, alive = psutil.wait_procs(workers, timeout=10)
        alive = [p for p in alive if p.status() != psutil.STATUS_ZOMBIE]
        assert not alive, alive
    finally:
        proc.kill()
        for w in locals().get("workers", []):  # a failing run must not leave them behind
            with contextlib.suppress(psutil.Error):
                w.kill()
        proc.stdout.close()
        proc.stderr.close()


def _slow_square(job):
    import time

    time.sleep(0.3)
    return {"y": job[1] ** 2}


def test_dask_failure_paths_give_clear_messages_and_resume(tmp_path):
    """Issue 13.14: a worker that dies too often (KilledWorker) and a scheduler
    killed mid-run stop with ExecutionError (exit 1, a message, no traceback);
    the journal then resumes exactly the missing jobs."""
    import time

    distributed = pytest.importorskip("dask.distributed")
    import dask

    from lindelta.sweep.executors import DaskExecutor, ExecutionError, run_journaled, stream

    opts = dict(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with distributed.LocalCluster(**opts) as cluster:
            with DaskExecutor(cluster.scheduler_address, worker_timeout=20) as ex:
                with pytest.raises(ExecutionError, match=r"a Dask worker died running a batch "
                                                         r"of 1 runs.*KilledWorker.*run the "
                                                         r"same command again to resume"):
                    list(stream(_kill_own_worker, ["die"], ex, batch_size=1, progress=False))
    jobs = [(f"j{i}", float(i)) for i in range(8)]
    j = tmp_path / "jobs.jsonl"
    # threads in this process (quick to start) are enough to lose a scheduler
    opts = dict(opts, processes=False, protocol="tcp://")
    with distributed.LocalCluster(**opts) as cluster:
        ex = DaskExecutor(cluster.scheduler_address, worker_timeout=3, connect_timeout=2)
        with ex:
            it = run_journaled(_slow_square, jobs, j, ex, key=lambda x: x[0], batch_size=1,
                               progress=False)
            next(it)  # one job done and on disk
            cluster.close()  # the scheduler goes away mid-run
            t0 = time.monotonic()
            with pytest.raises(ExecutionError, match="lost the Dask scheduler at tcp://"
                                                     r".*run the same command again to resume"):
                list(it)
            assert time.monotonic() - t0 < 30
    done = [r["id"] for r in lines(j)]
    assert 1 <= len(done) < 8
    with distributed.LocalCluster(**opts) as cluster:
        with DaskExecutor(cluster.scheduler_address) as ex:
            rest = [r["id"] for _, r in run_journaled(_slow_square, jobs, j, ex,
                                                      key=lambda x: x[0], progress=False)]
    assert sorted(done + rest) == [f"j{i}" for i in range(8)]  # each exactly once
    assert {r["id"]: r["y"] for r in lines(j)} == {f"j{i}": float(i) ** 2 for i in range(8)}


def test_the_clients_reconnect_traceback_is_not_printed_after_a_lost_scheduler(caplog):
    """Campaign finding (dask, killed scheduler): besides lindelta's one-line
    "lost the Dask scheduler", distributed.client logged the traceback of its
    reconnect task, cancelled when the executor closed the client (an ERROR
    record whose exc_info is CancelledError), and a "Failed to reconnect"
    line. The executor drops those two records and only those."""
    import asyncio
    import logging

    pytest.importorskip("dask.distributed")
    from lindelta.sweep.executors import DaskExecutor

    ex = DaskExecutor("tcp://127.0.0.1:1", connect_timeout=0.2)
    with pytest.raises(LindeltaError, match="cannot connect to the Dask scheduler"):
        ex.__enter__()          # the filter is in place from the first connection on
    log = logging.getLogger("distributed.client")
    caplog.clear()
    with caplog.at_level(logging.ERROR, logger="distributed.client"):
        try:
            raise asyncio.CancelledError
        except asyncio.CancelledError:
            log.exception("")                                 # the reconnect's record
        log.error("Failed to reconnect to scheduler after 2.00 seconds, closing client")
        try:
            raise OSError("a real failure")
        except OSError:
            log.exception("something else")
    shown = [(r.getMessage(), r.exc_info[0] if r.exc_info else None) for r in caplog.records
             if r.name == "distributed.client"]
    assert shown == [("something else", OSError)]


def test_ctrl_c_on_a_sweep_exits_130_without_tracebacks_and_resumes(tmp_path):
    """Issue 13.15: Ctrl-C (SIGINT to the whole process group, as a terminal
    sends it) while one worker is busy and the other idle: exit 130, no
    KeyboardInterrupt traceback from any process, the journal resumes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    # run 0 is long (it keeps one worker busy), runs 1 and 2 short: the second
    # worker is idle, waiting for work, when Ctrl-C comes
    body = """
    [sweep]
    mode = "grid"
    batch_size = 1
    [sweep.grid]
    "simulation.duration" = [150.0, 0.1, 0.2]
    """
    # a short physics step keeps run 0 busy on any machine (at 1 ms its 150 s
    # took under 2 s on a fast one, and the sweep was over before the Ctrl-C)
    base = (BASE.replace('type = "rigid-rod"\n', 'type = "rigid-rod"\nphysics_dt = 1e-5\n')
            + '[base.trajectory]\ntype = "hold"\npoint = [0.0, 0.0, 0.6]\n')
    path = write(tmp_path, body, base=base)
    out = tmp_path / "o"
    # SIGINT at its default in the child, as in a terminal (a suite run in the
    # background of a shell, e.g. under nohup, would have it ignored)
    proc = subprocess.Popen([sys.executable, "-m", "lindelta", "sweep", str(path), "--out",
                             str(out), "--workers", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        rj = out / "runs.jsonl"
        t0 = time.monotonic()
        while time.monotonic() - t0 < 600 and proc.poll() is None:  # a loaded machine
            if rj.exists() and rj.read_text().count("\n") >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.5)  # the idle worker is back in its queue
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    # one line after the progress bar, the sweep's own account (it printed its
    # line and then the CLI its "lindelta: interrupted" below it)
    said = [ln for ln in err.splitlines() if ln.startswith("lindelta")]
    assert len(said) == 1 and said[0].startswith("lindelta: interrupted; 2 of 3 runs are "
                                                 "saved in"), err
    assert "run the same command again to resume" in said[0], err
    assert (out / "RUNNING").exists() and not (out / ".lindelta-lock").exists()
    inv = json.loads((out / "sweep.json").read_text())["invocations"]
    assert inv[-1]["outcome"] == "interrupted"
    # resumable: the two short runs are on disk, whole; only the long one is left
    spec = load_sweep(path)
    offsets, torn = read_runs(out / "runs.jsonl", spec)
    assert torn == 0 and sorted(np.flatnonzero(offsets >= 0).tolist()) == [1, 2]


def test_ctrl_c_after_a_sweeps_runs_says_to_resume_without_force(tmp_path, capsys, monkeypatch):
    """A Ctrl-C after every run is saved, while the summaries are written:
    the directory is left marked incomplete, and the advice is to resume with
    the same command, not to redo it with --force (which starts over)."""
    import lindelta.sweep.run as sweep_run
    from lindelta.cli import main

    sf = write(tmp_path, GRID)
    out = tmp_path / "o"
    summaries = sweep_run.write_summaries

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "write_summaries", ctrl_c)
    assert main(["sweep", str(sf), "--out", str(out), "--workers", "1"]) == 130
    said = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("lindelta")]
    assert said == [f"lindelta: interrupted before its results were all written: {out} is "
                    f"left marked incomplete (the file RUNNING) with its finished runs saved: "
                    f"run the same command again, without --force, to resume"], said
    assert (out / "RUNNING").exists() and len((out / "runs.jsonl").read_text().splitlines()) == 6
    monkeypatch.setattr(sweep_run, "write_summaries", summaries)
    assert main(["sweep", str(sf), "--out", str(out), "--workers", "1"]) == 0
    assert "6 already done, 0 computed now" in capsys.readouterr().out
    assert not (out / "RUNNING").exists()
