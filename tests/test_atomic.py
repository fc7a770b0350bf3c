"""Results that cannot lie (issue 5): a run killed at any moment leaves either
complete results or visibly incomplete ones, never a half-written file that
looks complete; results.json holds what is needed to rerun the run."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lindelta import io as lio
from lindelta.experiments.outputs import read_timeseries_csv

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_ctc.toml"


def _check_dir(d: Path):
    """What a user finds after a kill: returns 'complete', 'incomplete' or 'empty'."""
    names = {p.name for p in d.iterdir()} if d.exists() else set()
    # no temporary file is ever left under a final name; temporaries are dot-files
    finals = {n for n in names if not n.startswith(".")}
    assert finals <= {"results.json", "timeseries.csv", "RUNNING"}, finals
    if "results.json" in finals:
        doc = json.loads((d / "results.json").read_text())  # never half-written
    if "RUNNING" in finals:
        return "incomplete"  # killed mid-run: the marker says so
    if "results.json" not in finals:
        assert not finals, finals  # killed before anything was written
        return "empty"
    if not doc["complete"]:
        return "incomplete"
    # complete: every output is whole and agrees with results.json
    ts = read_timeseries_csv(d / "timeseries.csv")
    (entry,) = doc["runs"].values()
    n = entry["metrics"]["n_samples"]
    assert len(ts["t_s"]) == n
    assert np.isfinite(ts["q1_m"]).all()
    return "complete"


def _wait_for(path: Path, proc, timeout=60.0):
    t0 = time.monotonic()
    while not path.exists() and proc.poll() is None and time.monotonic() - t0 < timeout:
        time.sleep(0.01)


def test_killed_runs_leave_complete_or_visibly_incomplete_results(tmp_path):
    # a long rigid-rod run (100,000 ticks, a 100,000-row CSV) so that kills land
    # in start-up, in simulation and in writing; kills are timed from the moment
    # the RUNNING marker appears, not from launch, so the test does not depend on
    # the machine's speed
    seen = set()
    plan = [None, 0.0, 0.4, 0.9, 1.5, 2.2]
    for k, after_running in enumerate(plan):
        out = tmp_path / f"run{k}"
        cmd = [sys.executable, "-m", "lindelta", "simulate", str(EXAMPLE), "--out", str(out),
               "--set", "plant.type=rigid-rod", "--set", "simulation.duration=25",
               "--set", "simulation.control_rate=4000", "--set", "plant.physics_dt=0.00025"]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if after_running is None:
            assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
        else:
            _wait_for(out / "RUNNING", proc)
            time.sleep(after_running)
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        state = _check_dir(out)
        assert state in ("complete", "incomplete", "empty")
        seen.add(state)
        proc.stderr.close()
    assert "complete" in seen  # the unkilled run
    assert "incomplete" in seen  # the kill right after RUNNING appeared, at least


def test_atomic_write_interrupted_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "results.json"
    lio.atomic_write_json(target, {"complete": True, "n": 1})

    class Boom(Exception):
        pass

    def dying_fsync(fd):
        raise Boom("killed while writing")

    monkeypatch.setattr(os, "fsync", dying_fsync)
    with pytest.raises(Boom):
        lio.atomic_write_json(target, {"complete": True, "n": 2})
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"complete": True, "n": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]  # no temp left


def test_atomic_outputs_have_the_usual_file_mode(tmp_path):
    p = lio.atomic_write_text(tmp_path / "a.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_results_json_holds_what_a_rerun_needs(tmp_path):
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "lindelta", "simulate", str(ROOT / "examples" / "faults.toml"),
           "--out", str(out), "--set", "plant.type=rigid-rod", "--set",
           "simulation.duration=0.5"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode in (0, 1), r.stderr
    doc = json.loads((out / "results.json").read_text())
    assert doc["lindelta_version"]
    prov = doc["provenance"]
    for key in ("numpy", "mujoco", "numba", "python"):
        assert prov.get(key), key
    assert doc["format_version"] == 2 and doc["kind"] == "simulate"
    (entry,) = doc["runs"].values()
    cfg = entry["config"]
    for table in ("robot", "trajectory", "controller", "plant", "simulation", "sensor"):
        assert table in cfg, table
    assert "seed" in cfg["sensor"] and entry["seeds"]["sensor"] == cfg["sensor"]["seed"]
    # the resolved config reruns to the same result
    from lindelta.config import Experiment, run_experiment

    again = run_experiment(Experiment.from_dict(cfg, source="results.json"))
    ts = read_timeseries_csv(out / "timeseries.csv")
    np.testing.assert_allclose(again.q[:, 0], ts["q1_m"], rtol=0, atol=1e-11)


def test_force_never_overwrites_files_lindelta_did_not_write(tmp_path):
    from lindelta.errors import OutputError

    d = tmp_path / "mine"
    d.mkdir()
    (d / "results.json").write_text("my own notes")
    (d / "keep.txt").write_text("keep")
    with pytest.raises(OutputError, match="not empty"):
        lio.OutputDir(d)
    out = lio.OutputDir(d, force=True)
    with pytest.raises(OutputError, match="lindelta did not write it"):
        out.file("results.json")
    lio.atomic_write_text(out.file("table.md"), "ours")
    assert (d / "results.json").read_text() == "my own notes"
    assert (d / "keep.txt").read_text() == "keep"
    # a second forced run may replace lindelta's own file, still not the user's
    out2 = lio.OutputDir(d, force=True)
    lio.atomic_write_text(out2.file("table.md"), "ours again")
    with pytest.raises(OutputError):
        out2.file("keep.txt")
    assert (d / "table.md").read_text() == "ours again"


def test_force_removes_only_temporaries_of_its_own_outputs(tmp_path):
    d = tmp_path / "r"
    out = lio.OutputDir(d)
    lio.atomic_write_text(out.file("results.json"), "{}")
    (d / ".results.json.abc123.tmp").write_text("torn")   # left by a killed run
    (d / ".other.xyz.tmp").write_text("not ours")
    lio.OutputDir(d, force=True)
    assert not (d / ".results.json.abc123.tmp").exists()
    assert (d / ".other.xyz.tmp").exists()


def test_forced_rerun_leaves_no_stale_output_of_an_earlier_run(tmp_path):
    d = tmp_path / "r"
    first = lio.OutputDir(d)
    first.start()
    lio.atomic_write_text(first.file("timeseries_ctc.csv"), "old")
    lio.atomic_write_text(first.file("results.json"), "{}")
    first.finish()
    (d / "notes.txt").write_text("mine")
    second = lio.OutputDir(d, force=True)
    second.start()
    lio.atomic_write_text(second.file("results.json"), '{"new": 1}')
    # until the new run is complete, the old outputs stay (RUNNING marks it)
    assert (d / "timeseries_ctc.csv").exists() and (d / "RUNNING").exists()
    second.finish()
    assert sorted(p.name for p in d.iterdir()) == [".lindelta-output", "notes.txt",
                                                   "results.json"]
    assert (d / ".lindelta-output").read_text().split() == ["results.json"]
