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


_HOLD = """
import sys, time
from lindelta import io as lio
out = lio.OutputDir(sys.argv[1], force=True)
mode = sys.argv[2]
if mode == "write":  # killed in the middle of an atomic write
    with lio.atomic_open(out.file("results.json")) as fh:
        fh.write("half")
        fh.flush()
        print("ready", flush=True)
        time.sleep(120)
else:  # hold the directory
    print("ready", flush=True)
    time.sleep(120)
"""


def _holder(d: Path, mode: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", _HOLD, str(d), mode], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.strip() == "ready", proc.stderr.read()
    return proc


def _stop(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait(timeout=30)
    proc.stdout.close()
    proc.stderr.close()


def test_force_removes_only_the_temporaries_lindelta_recorded(tmp_path):
    """Issue 13.1: user files named like lindelta's temporaries survive --force;
    the temporary a killed lindelta run recorded is removed."""
    d = tmp_path / "r"
    out = lio.OutputDir(d)
    lio.atomic_write_text(out.file("results.json"), "{}")
    lio.atomic_write_text(out.file("timeseries.csv"), "t_s\n")
    out.finish()
    proc = _holder(d, "write")
    _stop(proc)  # SIGKILL mid-write: its temporary stays
    left = [p.name for p in d.iterdir() if p.name.startswith(".results.json.")]
    assert len(left) == 1 and (d / left[0]).read_text() == "half"
    mine = {".results.json.backup.tmp": "my backup", ".timeseries.csv.v1.tmp": "v1",
            ".other.xyz.tmp": "not ours"}
    for name, text in mine.items():
        (d / name).write_text(text)
    again = lio.OutputDir(d, force=True)
    assert not (d / left[0]).exists()  # recorded by the killed run: removed
    for name, text in mine.items():  # look like temporaries, not recorded: kept
        assert (d / name).read_text() == text, name
    lio.atomic_write_text(again.file("results.json"), "{}")
    again.finish()
    assert (d / "results.json").read_text() == "{}"
    assert sorted(p.name for p in d.iterdir() if p.name.startswith(".lindelta")) == \
        [".lindelta-output"]  # no lock or journal left after a finished run


def test_a_second_run_into_a_locked_directory_is_refused_naming_the_holder(tmp_path):
    """Issue 13.4/13.5: an exclusive lock; refused from any process, even with force."""
    from lindelta.errors import OutputError

    d = tmp_path / "r"
    proc = _holder(d, "hold")
    try:
        with pytest.raises(OutputError, match=rf"in use by another lindelta run: pid {proc.pid} "
                                              r"on host .*since 20"):
            lio.OutputDir(d, force=True)
        assert sorted(p.name for p in d.iterdir()) == [".lindelta-lock", ".lindelta-output",
                                                       ".lindelta-temps"]
    finally:
        _stop(proc)
    # the kernel dropped the lock with the killed holder: no stale lock
    out = lio.OutputDir(d, force=True)
    out.finish()


def test_within_one_process_an_unfinished_run_is_taken_over_by_the_same_thread(tmp_path):
    import threading

    from lindelta.errors import OutputError

    d = tmp_path / "r"
    first = lio.OutputDir(d)  # a run that raised: never finished
    first.start()
    errors = []

    def other():
        try:
            lio.OutputDir(d, force=True)
        except OutputError as exc:
            errors.append(str(exc))

    t = threading.Thread(target=other)
    t.start()
    t.join()
    assert len(errors) == 1 and "another thread of this process" in errors[0]
    second = lio.OutputDir(d, force=True)  # same thread: takes over
    second.start()
    second.finish()
    assert not (d / "RUNNING").exists() and not (d / ".lindelta-lock").exists()
    third = lio.OutputDir(d, force=True)
    third.finish()


def test_a_user_file_under_the_lock_name_is_not_touched(tmp_path):
    from lindelta.errors import OutputError

    d = tmp_path / "r"
    d.mkdir()
    (d / ".lindelta-lock").write_text("my own file")
    with pytest.raises(OutputError, match="lindelta did not write it"):
        lio.OutputDir(d, force=True)
    assert (d / ".lindelta-lock").read_text() == "my own file"


def test_concurrent_simulate_runs_are_refused_not_mixed(tmp_path, capsys):
    """Issue 13.4 through the CLI: simulate, reproduce and sweep into a held
    directory exit 2 naming the holder, and write nothing there."""
    from lindelta.cli import main

    d = tmp_path / "r"
    proc = _holder(d, "hold")
    try:
        before = sorted(p.name for p in d.iterdir())
        cfg = tmp_path / "c.toml"
        cfg.write_text('[controller]\ntype = "ctc"\nkp = 1500.0\nkv = 200.0\n[plant]\ntype = "rigid-rod"\n'
                       "[simulation]\nduration = 0.05\n")
        sweep = tmp_path / "s.toml"
        sweep.write_text('base = "c.toml"\n[sweep]\nmode = "grid"\n[sweep.grid]\n'
                         '"controller.kp" = [1000.0, 1500.0]\n')
        for argv in (["simulate", str(cfg), "--out", str(d), "--force"],
                     ["reproduce", "--plant", "rigid-rod", "--out", str(d), "--force"],
                     ["sweep", str(sweep), "--out", str(d), "--workers", "1", "--force"]):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert f"in use by another lindelta run: pid {proc.pid}" in err, (argv, err)
            assert sorted(p.name for p in d.iterdir()) == before
    finally:
        _stop(proc)


def test_config_size_and_nesting_are_capped_and_a_bom_is_accepted(tmp_path):
    """Issue 13.13 and 18 (first bullet)."""
    import resource

    from lindelta.config import load_experiment
    from lindelta.errors import ConfigError


    def cap():  # an unbounded read must fail the test, not take the machine's memory
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

    r = subprocess.run([sys.executable, "-m", "lindelta", "simulate", "/dev/zero", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120,
                       preexec_fn=cap)
    assert r.returncode == 2, r.stderr
    assert "/dev/zero: config file is larger than 1,000,000 bytes" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()
    big = tmp_path / "big.toml"
    big.write_text("# padding\n" * 100_001)
    with pytest.raises(ConfigError, match="larger than 1,000,000 bytes"):
        load_experiment(big)
    deep = tmp_path / "deep.toml"
    deep.write_text("[[" + ".".join(["a"] * 600) + "]]\n")
    with pytest.raises(ConfigError, match=r"deep\.toml: tables or arrays are nested more than "
                                          r"32 levels deep, at a\.a\.a"):
        load_experiment(deep)
    inline = tmp_path / "inline.toml"
    inline.write_text("x = " + "[" * 600 + "]" * 600 + "\n")
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_experiment(inline)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + b'[controller]\ntype = "ctc"\nkp = 900.0\nkv = 60.0\n')
    assert load_experiment(bom).resolved["controller"]["kp"] == 900.0
    u16 = tmp_path / "u16.toml"
    u16.write_bytes('[controller]\ntype = "pid"\n'.encode("utf-16"))
    with pytest.raises(ConfigError, match="UTF-16 text.*save it as UTF-8"):
        load_experiment(u16)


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
    assert lio.marker_names(d) == ["results.json"]


def test_a_directory_claimed_by_a_run_that_wrote_nothing_is_reusable(tmp_path):
    """A run refused or interrupted after claiming its directory but before
    writing any output leaves only its marks (RUNNING, the marker): the next
    run may use the directory without --force. Once an output exists, it is
    protected again (found by a newcomer's try: `cycle` refusing a span left
    the directory unusable, 'already holds lindelta results')."""
    from lindelta.errors import OutputError
    from lindelta.io import OutputDir, atomic_write_text

    p = tmp_path / "o"
    o = OutputDir(p)
    o.file("results.json")
    o.start()
    o.close()
    assert (p / "RUNNING").exists() and not (p / "results.json").exists()
    o = OutputDir(p)                     # no --force needed: nothing to protect
    atomic_write_text(o.file("results.json"), "{}\n")
    o.start()
    o.finish()
    with pytest.raises(OutputError, match="already holds lindelta results"):
        OutputDir(p)


def test_every_json_file_lindelta_writes_is_strict(tmp_path):
    """atomic_write_json (tune.json, compare.json, sweep.json, cycle.json,
    workspace.json) wrote bare NaN and Infinity, which strict JSON readers
    refuse: a non-finite number is null, numpy numbers are plain ones."""
    import json

    import numpy as np

    from lindelta.io import atomic_write_json

    def refuse(name):
        raise ValueError(f"bare {name} in the file")

    p = atomic_write_json(tmp_path / "x.json",
                          {"nan": float("nan"), "inf": np.float64(np.inf),
                           "arr": np.array([1.0, -np.inf]), "n": np.int64(3)})
    doc = json.loads(p.read_text(), parse_constant=refuse)
    assert doc == {"nan": None, "inf": None, "arr": [1.0, None], "n": 3}
