"""`lindelta reproduce` on the rigid-rod plant: the paper's finding, every output,
the results schema, the time series round trip, and refusal to overwrite."""

import importlib
import json
import math

import numpy as np
import pytest

from lindelta.errors import OutputError, SimulationError
from lindelta.experiments.metrics import PAPER_TABLE3
from lindelta.experiments.outputs import read_timeseries_csv, stack, write_timeseries_csv
from lindelta.experiments.reproduce import OUTPUT_FILES, format_table, reproduce
from lindelta.simulation import SimResult

# the module (the package attribute of the same name is the function)
rep_mod = importlib.import_module("lindelta.experiments.reproduce")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    results = reproduce(out, plant="rigid-rod", progress=False)
    return out, results


def test_ctc_beats_pid_in_y_and_z(run):
    _, res = run
    ctc, pid = res["runs"]["ctc"]["rmse_m"], res["runs"]["pid"]["rmse_m"]
    assert ctc["y"] < pid["y"]
    assert ctc["z"] < pid["z"]
    # the Y RMSE is dominated by the paper's 25 mm start error: same order as the paper's
    for name in ("ctc", "pid"):
        ratio = res["runs"][name]["rmse_m"]["y"] / PAPER_TABLE3[name]["rmse_m"]["y"]
        assert 0.5 < ratio < 2.0


def test_every_output_file_written_and_nonempty(run):
    out, _ = run
    for name in OUTPUT_FILES:
        path = out / name
        assert path.is_file(), name
        assert path.stat().st_size > 0, name
    for name in OUTPUT_FILES:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (out / "RUNNING").exists()


def test_results_json_schema(run):
    out, returned = run
    res = json.loads((out / "results.json").read_text())
    assert res["runs"]["ctc"]["rmse_m"] == pytest.approx(returned["runs"]["ctc"]["rmse_m"])
    for key in ("lindelta_version", "plant", "complete", "runs", "paper", "provenance", "config"):
        assert key in res, key
    assert res["plant"] == "rigid-rod" and res["complete"] is True
    assert res["paper"] == PAPER_TABLE3
    for name in ("ctc", "pid"):
        m = res["runs"][name]
        assert set(m["rmse_m"]) == {"x", "y", "z"}
        assert len(m["joint_rmse_m"]) == 3
        for key in ("max_abs_error_m", "max_abs_force_n"):
            assert math.isfinite(m[key]) and m[key] > 0
        assert m["complete"] is True
        # the 25 mm start error in Y is the largest error of either run
        assert m["max_abs_error_m"] == pytest.approx(0.025, rel=1e-6)
    prov = res["provenance"]
    for key in ("lindelta", "python", "numpy", "numba", "mujoco", "platform", "machine"):
        assert key in prov
    # the same facts as before, in the loader's own schema: one resolved
    # configuration per run (see test_recorded_configs_load_and_rerun)
    cfg = res["config"]
    assert set(cfg["runs"]) == {"ctc", "pid"}
    for name in ("ctc", "pid"):
        run_cfg = cfg["runs"][name]
        assert run_cfg["robot"]["L"] == 0.365
        assert run_cfg["robot"]["gravity"] == [0.0, -9.81, 0.0]
        assert run_cfg["trajectory"]["type"] == "helix" and run_cfg["trajectory"]["r0"] == 0.025
        sim = run_cfg["simulation"]
        assert sim["control_rate"] == 1000 and sim["duration"] == 10 and sim["start"] == "paper"
        assert run_cfg["plant"]["type"] == "rigid-rod"
        assert res["seeds"][name] == {"sensor": run_cfg["sensor"]["seed"]}
    ctc, pid = cfg["runs"]["ctc"]["controller"], cfg["runs"]["pid"]["controller"]
    assert ctc["type"] == "ctc" and ctc["kp"] == 1500 and ctc["kv"] == 200
    assert (ctc["model"], ctc["w"]) == ("mass-split", 0.5)
    assert pid["type"] == "pid" and (pid["kp"], pid["ki"], pid["kd"]) == (2500, 200, 350)
    assert cfg["plant"]["name"] == "rigid-rod" and cfg["plant"]["physics_dt"] > 0


def test_recorded_configs_load_and_rerun(run):
    """Each run's configuration in results.json loads as an experiment, and a
    rerun of its first 0.5 s gives the saved q (the CSV's 12 significant digits)."""
    from lindelta.config import Experiment, paper_experiment, run_experiment

    out, _ = run
    res = json.loads((out / "results.json").read_text())
    for name in ("ctc", "pid"):
        exp = Experiment.from_dict(res["config"]["runs"][name], source=f"results {name}")
        assert exp.resolved == paper_experiment(name, plant="rigid-rod").resolved
        again = run_experiment(exp.with_overrides({"simulation.duration": 0.5}))
        ts = read_timeseries_csv(out / f"timeseries_{name}.csv")
        n = again.t.size
        assert n == 501
        np.testing.assert_allclose(ts["t_s"][:n], again.t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(stack(ts, "q", "m")[:n], again.q, rtol=1e-10, atol=1e-13)
        # and the run did move: the check compares something
        assert np.ptp(again.q[:, 0]) > 1e-3


def test_paper_values_have_one_home():
    """reproduce holds no second copy of the paper's constants."""
    for name in ("CTC_GAINS", "PID_GAINS", "CTC_MODEL", "_controllers"):
        assert not hasattr(rep_mod, name), name


def test_table_files_show_ours_paper_and_ratio(run):
    out, res = run
    md = (out / "table3_rmse.md").read_text()
    txt = format_table(res)
    # the run described from its recorded configuration
    assert "10 s run at 1 kHz" in md and "over the 10 s run" in txt
    assert ("mass-split model (w = 0.5, Kp = 1500, Kv = 200); PID (Kp = 2500, Ki = 200, "
            "Kd = 350)") in md
    for text in (md, txt):
        assert "rigid-rod" in text
        y = res["runs"]["pid"]["rmse_m"]["y"]
        assert f"{y:.4e}" in text and "2.3000e-03" in text
        assert f"{y / 0.0023:.2f}" in text


def test_timeseries_csv_matches_results(run):
    out, res = run
    ts = read_timeseries_csv(out / "timeseries_ctc.csv")
    assert ts["t_s"].size == 10001 and ts["t_s"][-1] == pytest.approx(10.0)
    assert "complete=true" in ts["_comments"][0]
    e = stack(ts, "p_ref", "m", axes=True) - stack(ts, "p", "m", axes=True)
    rmse = np.sqrt(np.mean(e ** 2, axis=0))
    assert rmse == pytest.approx([res["runs"]["ctc"]["rmse_m"][a] for a in "xyz"], rel=1e-6)
    for col in ("q1_m", "qd3_m_s", "q_ref2_m", "f1_n", "p_ref_z_m"):
        assert col in ts


def test_csv_round_trip_with_extra_columns_and_incomplete_mark(tmp_path):
    n = 5
    rng = np.random.default_rng(0)
    arr = lambda: rng.normal(size=(n, 3))  # noqa: E731
    res = SimResult(t=np.arange(n) * 1e-3, q=arr(), qd=arr(), q_ref=arr(), qd_ref=arr(),
                    qdd_ref=arr(), p=arr(), p_ref=arr(), f=arr(),
                    extra={"constraint_residual_m": rng.random(n)}, complete=False,
                    message="plant failed at t = 0.004 s:\nresidual too large")
    path = tmp_path / "ts.csv"
    write_timeseries_csv(path, res, run="pid", plant="mujoco")
    ts = read_timeseries_csv(path)
    assert "complete=false" in ts["_comments"][0]
    assert ts["_comments"][1].startswith("INCOMPLETE: plant failed")
    np.testing.assert_allclose(stack(ts, "q", "m"), res.q, rtol=1e-11)
    np.testing.assert_allclose(stack(ts, "qdd_ref", "m_s2"), res.qdd_ref, rtol=1e-11)
    np.testing.assert_allclose(ts["constraint_residual_m"], res.extra["constraint_residual_m"],
                               rtol=1e-11)


def test_second_reproduce_refused_without_force_then_works_with_force(run):
    out, first = run
    with pytest.raises(OutputError, match="already holds lindelta results"):
        reproduce(out, plant="rigid-rod", progress=False)
    again = reproduce(out, plant="rigid-rod", force=True, progress=False)
    assert again["runs"]["ctc"]["rmse_m"] == pytest.approx(first["runs"]["ctc"]["rmse_m"],
                                                           rel=1e-12)
    assert json.loads((out / "results.json").read_text())["complete"] is True


def test_failed_run_is_saved_marked_incomplete_and_reraised(tmp_path, monkeypatch):
    real = rep_mod.simulate

    def failing(plant, controller, *args, **kwargs):
        res = real(plant, controller, *args, **kwargs)
        if controller.name == "pid":
            part = res.head(1234)
            part.complete = False
            part.message = "injected failure at t = 1.234 s"
            raise SimulationError(part.message, result=part)
        return res

    monkeypatch.setattr(rep_mod, "simulate", failing)
    with pytest.raises(SimulationError, match="injected"):
        reproduce(tmp_path / "out", plant="rigid-rod", progress=False)
    out = tmp_path / "out"
    res = json.loads((out / "results.json").read_text())
    assert res["complete"] is False
    assert res["runs"]["ctc"]["complete"] is True
    assert res["runs"]["pid"]["complete"] is False
    assert res["runs"]["pid"]["n_samples"] == 1234
    ts = read_timeseries_csv(out / "timeseries_pid.csv")
    assert ts["t_s"].size == 1234 and "complete=false" in ts["_comments"][0]
    assert (out / "RUNNING").exists()
    assert "INCOMPLETE" in (out / "table3_rmse.md").read_text()


def test_unknown_plant_refused_before_writing(tmp_path):
    from lindelta.errors import ParameterError

    with pytest.raises(ParameterError, match="unknown plant"):
        reproduce(tmp_path / "x", plant="simscape", progress=False)
    assert not (tmp_path / "x").exists()


def test_reference_plant_block_on_the_mujoco_plant(tmp_path, monkeypatch):
    """On the MuJoCo plant the rigid-rod comparison runs are paper_experiment
    runs too, recorded with their configurations (shortened to 0.2 s here)."""
    pytest.importorskip("mujoco")
    from lindelta import config

    def short(controller, plant="mujoco"):
        return config.paper_experiment(controller, plant).with_overrides(
            {"simulation.duration": 0.2})

    monkeypatch.setattr(rep_mod, "paper_experiment", short)
    res = reproduce(tmp_path / "mj", plant="mujoco", progress=False)
    assert res["complete"] is True
    ref = res["reference_plant"]
    assert ref["plant"] == "rigid-rod"
    for name in ("ctc", "pid"):
        assert res["config"]["runs"][name]["plant"]["type"] == "mujoco"
        rcfg = ref["config"]["runs"][name]
        assert rcfg["plant"]["type"] == "rigid-rod"
        assert rcfg["controller"] == res["config"]["runs"][name]["controller"]
        assert config.Experiment.from_dict(rcfg).resolved == rcfg
        # the two plants follow nearly the same path (sub-mm over 0.2 s) but not exactly
        d = ref["runs"][name]["max_platform_difference_m"]
        assert 0 < d < 1e-3, d
    md = (tmp_path / "mj" / "table3_rmse.md").read_text()
    assert "0.2 s run at 1 kHz" in md
    assert "mass-split model (w = 0.5, Kp = 1500, Kv = 200); PID (Kp = 2500, Ki = 200, Kd = 350)" in md


def test_a_users_file_under_an_output_name_is_refused_before_any_run(tmp_path):
    import time as _time

    from lindelta.errors import OutputError
    from lindelta.experiments.reproduce import reproduce as _reproduce

    d = tmp_path / "mine"
    d.mkdir()
    (d / "fig5_joint_errors.png").write_bytes(b"my own figure")
    t0 = _time.perf_counter()
    with pytest.raises(OutputError, match="lindelta did not write it"):
        _reproduce(d, plant="rigid-rod", force=True, progress=False)
    assert _time.perf_counter() - t0 < 1.0  # refused up front, nothing simulated
    assert (d / "fig5_joint_errors.png").read_bytes() == b"my own figure"
    assert not (d / "results.json").exists()
