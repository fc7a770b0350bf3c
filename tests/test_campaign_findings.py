"""Findings of the closing hostile campaign (issue 13, campaign/hostile.py):
each test failed before its fix."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import pytest

from lindelta.cli import main
from lindelta.config import paper_experiment
from lindelta.errors import ConfigError
from lindelta.io import MARKER
from lindelta.sweep import run_sweep

PRINTER = ('[robot]\na = 0.12\nc = 0.02\nd = 0.03\nL = 0.25\nz_min = 0.25\nz_max = 0.45\n'
           'm_p = 0.1\nm_s = 0.15\nm_l = 0.02\ngravity = [0.0, 0.0, -9.81]\n'
           'rod_radius = 0.003\nparallelogram_width = 0.04\n')


# --------------------------------------------------------------------------- #
# plant.xy_radius beyond the robot's reach was refused only when the MuJoCo
# model was built, after the output directory had been claimed (RUNNING left,
# the message naming neither file nor key)
@pytest.mark.parametrize("xy", [10.0, 0.5])
def test_unreachable_xy_radius_is_refused_at_load_naming_the_key(xy):
    with pytest.raises(ConfigError) as info:
        paper_experiment("ctc", plant="mujoco").with_overrides({"plant.xy_radius": xy})
    msg = str(info.value)
    assert "[plant] xy_radius" in msg and "out of reach" in msg, msg
    assert info.value.table == "plant" and info.value.key == "xy_radius"


def test_unreachable_xy_radius_leaves_the_directory_unclaimed(tmp_path, capsys):
    cfg = tmp_path / "printer.toml"
    cfg.write_text(PRINTER + '[trajectory]\ntype = "hold"\npoint = [0.0, 0.0, 0.35]\n'
                   '[controller]\ntype = "ctc"\nkp = 1500.0\nkv = 200.0\n'
                   '[plant]\ntype = "mujoco"\nxy_radius = 10.0\n'
                   '[simulation]\nduration = 0.05\nstart = [0.0, 0.0, 0.35]\n')
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{cfg}: [plant] xy_radius" in err, err
    assert not out.exists()
    # a reachable disc of the same robot runs
    cfg.write_text(cfg.read_text().replace("xy_radius = 10.0", "xy_radius = 0.05"))
    assert main(["simulate", str(cfg), "--out", str(out)]) == 0
    assert json.loads((out / "results.json").read_text())["complete"] is True


# --------------------------------------------------------------------------- #
# a sweep interrupted after it claimed its directory but before it wrote
# sweep.json left a directory that the same command refused to resume
SWEEP = ('[base.plant]\ntype = "rigid-rod"\n[base.controller]\ntype = "ctc"\nkp = 1500.0\n'
         'kv = 200.0\n[base.simulation]\nduration = 0.05\n[sweep]\nmode = "grid"\n'
         '[sweep.grid]\n"controller.kp" = [1000.0, 1500.0]\n')


def test_a_sweep_interrupted_before_sweep_json_resumes(tmp_path):
    sf = tmp_path / "s.toml"
    sf.write_text(SWEEP)
    out = tmp_path / "out"
    out.mkdir()
    # the state such a sweep leaves: its claims recorded, nothing written yet
    (out / MARKER).write_text("sweep.json\nruns.jsonl\nsummary.csv\nsummary.md\n")
    s = run_sweep(sf, out, workers=0, progress=False)
    assert (s.n_runs, s.n_computed, s.n_complete) == (2, 2, 2)
    assert len((out / "runs.jsonl").read_text().splitlines()) == 2


def test_a_directory_with_other_files_is_still_refused_without_force(tmp_path):
    sf = tmp_path / "s.toml"
    sf.write_text(SWEEP)
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("sweep.json\nruns.jsonl\n")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(Exception, match="already holds lindelta results"):
        run_sweep(sf, out, workers=0, progress=False)
    (out / "notes.txt").unlink()
    (out / MARKER).write_text("results.json\ntimeseries.csv\n")  # a simulate output
    for name in ("results.json", "timeseries.csv"):
        (out / name).write_text("x\n")
    with pytest.raises(Exception, match="already holds lindelta results"):
        run_sweep(sf, out, workers=0, progress=False)


# --------------------------------------------------------------------------- #
# Ctrl-C while the command line was being built (the plug-ins' imports: MuJoCo
# starts a subprocess to probe GLFW) gave a KeyboardInterrupt traceback
def test_ctrl_c_while_the_parser_is_built_is_exit_130_without_a_traceback(monkeypatch, capsys):
    import lindelta.cli as cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["simulate", "x.toml", "--out", "o"]) == 130
    assert capsys.readouterr().err == "lindelta: interrupted\n"


# --------------------------------------------------------------------------- #
# API misuse that escaped as AttributeError / ValueError / TypeError instead
# of a LindeltaError naming the argument
def _api_misuses():
    import numpy as np

    import lindelta as ld

    R = ld.RobotParams.paper()
    plant, helix = ld.RigidRodPlant(R), ld.Helix.paper()
    ctc = ld.ComputedTorque(ld.MassSplitModel(R), 1500, 200)
    ref = ld.JointReference(np.zeros(3), np.zeros(3), np.zeros(3))
    return {
        "MassSplitModel('robot')": (lambda: ld.MassSplitModel("robot"), "robot must be"),
        "RigidRodModel(None)": (lambda: ld.RigidRodModel(None), "robot must be"),
        "terms('q', qd)": (lambda: ld.RigidRodModel(R).terms("q", [0, 0, 0]), "q must be"),
        "ctc(q (2,))": (lambda: ctc(0.0, [0.1, 0.1], [0, 0, 0], ref), "q must be 3 numbers"),
        "pid(ref=None)": (lambda: ld.PID(1, 0, 0)(0.0, [0.1] * 3, [0] * 3, None),
                          "ref must be (q, qd, qdd)"),
        "simulate(plant=None)": (lambda: ld.simulate(None, ctc, helix, 0.01), "plant must be"),
        "simulate(plant='rigid-rod')": (lambda: ld.simulate("rigid-rod", ctc, helix, 0.01),
                                        "plant must be"),
        "simulate(ctrl=None)": (lambda: ld.simulate(plant, None, helix, 0.01),
                                "controller must be"),
        "simulate(ctrl without reset)": (lambda: ld.simulate(plant, lambda t: 0, helix, 0.01),
                                         "controller must be"),
        "simulate(traj='helix')": (lambda: ld.simulate(plant, ctc, "helix", 0.01),
                                   "trajectory must be"),
        "simulate(sensor='x')": (lambda: ld.simulate(plant, ctc, helix, 0.01, sensor="x"),
                                 "sensor must be"),
        "Helix.evaluate('t')": (lambda: helix.evaluate("t"), "times must be numbers"),
    }


@pytest.mark.parametrize("name", list(_api_misuses()))
def test_api_misuse_raises_a_lindelta_error_naming_the_argument(name):
    from lindelta.errors import ParameterError

    fn, words = _api_misuses()[name]
    with pytest.raises(ParameterError, match=re.escape(words)):
        fn()


# --------------------------------------------------------------------------- #
# plant.ctrlrange: the last sample's force was logged unclipped (140 N with a
# 0.5 N ctrlrange), so max_abs_force_n and f1_n..f3_n were not the applied forces
def test_every_logged_force_is_within_the_engines_ctrlrange():
    import numpy as np

    from lindelta.config import run_experiment
    from lindelta.experiments.metrics import run_metrics

    exp = paper_experiment("ctc", plant="mujoco").with_overrides(
        {"simulation.duration": 0.1, "plant.ctrlrange": 0.5})
    res = run_experiment(exp, on_failure="return")
    assert np.isfinite(res.f).all()
    assert np.abs(res.f).max() == pytest.approx(0.5)  # it saturates, on every sample
    assert run_metrics(res)["max_abs_force_n"] <= 0.5


# MuJoCo's own warning reached stderr through logging's last-resort handler,
# beside the CLI's one line
def test_an_unstable_mujoco_run_prints_one_line(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[controller]\ntype = "ctc"\nkp = 1500.0\nkv = 200.0\n'
                   '[plant]\ntype = "mujoco"\nsolref = [0.002, 1e-09]\nphysics_dt = 0.0005\n'
                   '[simulation]\nduration = 0.1\n')
    # a fresh process: pytest's own log handlers would hide logging's last resort
    r = subprocess.run([sys.executable, "-m", "lindelta", "simulate", str(cfg), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("lindelta: error: the physics engine"), r.stderr


# --------------------------------------------------------------------------- #
# a sweep worker ignores Ctrl-C, but each run installed its own SIGINT handler:
# a Ctrl-C to the process group stopped the workers' runs in flight, and they
# were saved as finished runs "interrupted at t = ..." that a resume kept
def test_a_process_that_ignores_ctrl_c_runs_to_the_end(monkeypatch):
    import os
    import signal
    import threading

    import lindelta as ld

    robot = ld.RobotParams.paper()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    try:
        timer.start()
        res = ld.simulate(ld.RigidRodPlant(robot),
                          ld.ComputedTorque(ld.MassSplitModel(robot), 1500, 200),
                          ld.Hold(point=(0.0, 0.0, 0.5)), 60.0, start=[0.0, 0.0, 0.5],
                          on_failure="return")
        timer.join()
        assert res.complete, res.message
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, old)


def test_ctrl_c_while_lindelta_imports_exits_130_in_one_line(tmp_path):
    """The console script's entry point lives outside the package: a Ctrl-C
    during `import lindelta` (numpy, numba, the plug-ins: a second or more)
    gives the CLI's one line and exit status 130, not a traceback. Found by
    the campaign (interrupted sweeps 6 and 42)."""
    import shutil
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = Path(sys.executable).with_name("lindelta")
    if not script.is_file():
        script = shutil.which("lindelta")
    assert script, "the lindelta console script is installed with the package"
    cfg = Path(__file__).resolve().parents[1] / "examples" / "paper_ctc.toml"
    import os

    def sigint_blocked(pid):
        """True once the entry point has blocked SIGINT (Linux: /proc), None
        where that cannot be read. Before that the interpreter is still
        starting, where no Python code of lindelta can act."""
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("SigBlk:"):
                    return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
        except OSError:
            return None
        return None

    for delay in (0.0, 0.3, 0.8):
        # to the whole process group, as a terminal sends it: MuJoCo's import
        # starts a Python subprocess (GLFW's probe) that must not print either
        # (a 60-s run: the Ctrl-C lands before it ends, whenever the poll sees the block)
        p = subprocess.Popen([str(script), "simulate", str(cfg), "--out", str(tmp_path / "o"),
                              "--force", "--set", "simulation.duration=60"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        # until the entry point has blocked SIGINT; it does so only while the
        # command line imports (about 0.1 s: the heavy imports are the
        # command's own now), so a busy machine may not show it to this poll:
        # after 1.5 s the process is past the interpreter's start anyway
        t0 = time.monotonic()
        while sigint_blocked(p.pid) is False and time.monotonic() - t0 < 1.5:
            time.sleep(0.002)
        time.sleep(delay if sigint_blocked(p.pid) is not None else delay + 0.3)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=120)
        assert p.returncode == 130, (delay, p.returncode, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert "interrupted" in err


def test_ctrl_c_after_the_command_returned_leaves_its_exit_status(tmp_path):
    """Campaign finding (interrupted sweeps, case 36): a Ctrl-C that came
    after a sweep had finished, in the interpreter's shutdown, ended the
    process by SIGINT (exit -2) without a word; in an atexit callback it
    printed "Exception ignored ... KeyboardInterrupt" with a traceback. Once
    the command has returned, the entry point ignores SIGINT."""
    script = tmp_path / "finish.py"
    script.write_text(
        "import atexit, os, signal, sys\n"
        "import lindelta.cli\n"
        "import _lindelta_main\n"
        "lindelta.cli.main = lambda argv=None: 3                          # a finished command\n"
        "atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT))    # Ctrl-C at exit\n"
        "sys.exit(_lindelta_main.main())\n")
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=120, preexec_fn=lambda: signal.signal(signal.SIGINT,
                                                                     signal.SIG_DFL))
    assert (p.returncode, p.stderr) == (3, ""), p.stderr


# --------------------------------------------------------------------------- #
# A Ctrl-C while simulate wrote the results of a finished run (a 600-s run
# ends in 2 s on a fast machine, and its 124 MB CSV takes 8 s to write) said
# only "lindelta: interrupted": it did not say that nothing of the run was
# saved, nor that the directory was left marked incomplete
def test_ctrl_c_while_the_results_are_written_names_the_directory_left_incomplete(
        tmp_path, capsys, monkeypatch):
    import lindelta.experiments.outputs as outputs

    cfg = tmp_path / "printer.toml"
    cfg.write_text(PRINTER + '[trajectory]\ntype = "hold"\npoint = [0.0, 0.0, 0.35]\n'
                   '[controller]\ntype = "pd-gravity"\nkp = 2000.0\nkv = 100.0\n'
                   '[plant]\ntype = "rigid-rod"\n[simulation]\nduration = 0.2\n')
    out = tmp_path / "o"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 0
    capsys.readouterr()
    (out / "notes.txt").write_text("mine\n")
    before = (out / "results.json").read_bytes()
    written = outputs.write_timeseries_csv

    def ctrl_c_half_way(path, *args, **kwargs):
        written(path, *args, **kwargs)     # the CSV is this run's; results.json is not yet
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "write_timeseries_csv", ctrl_c_half_way)
    assert main(["simulate", str(cfg), "--out", str(out), "--force",
                 "--set", "simulation.duration=0.3"]) == 130
    err = capsys.readouterr().err
    assert err.startswith("lindelta: interrupted before its results were all written: "
                          f"{out} is left marked incomplete (the file RUNNING)"), err
    assert "with --force, to redo it" in err and err.count("\n") == 1, err
    assert (out / "RUNNING").exists() and (out / "results.json").read_bytes() == before
    assert (out / "notes.txt").read_text() == "mine\n"
    # a later call's Ctrl-C, before it starts anything, names no directory
    # (this one is an earlier call's)
    import lindelta.cli as cli

    def interrupted():
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(cli, "build_parser", interrupted)
        assert main(["simulate", str(cfg), "--out", str(out)]) == 130
    assert capsys.readouterr().err == "lindelta: interrupted\n"
    # the next run redoes it: complete, RUNNING gone, the user's file kept
    monkeypatch.setattr(outputs, "write_timeseries_csv", written)
    assert main(["simulate", str(cfg), "--out", str(out), "--force"]) == 0
    assert not (out / "RUNNING").exists() and (out / "notes.txt").read_text() == "mine\n"
    assert json.loads((out / "results.json").read_text())["complete"] is True
    # a Ctrl-C after the directory was finished (for a sweep: while its worker
    # pool shuts down) says that the results are complete
    from lindelta.io import OutputDir

    finish = OutputDir.finish

    def finish_then_ctrl_c(self):
        finish(self)
        raise KeyboardInterrupt

    monkeypatch.setattr(OutputDir, "finish", finish_then_ctrl_c)
    assert main(["simulate", str(cfg), "--out", str(out), "--force"]) == 130
    assert capsys.readouterr().err == (f"lindelta: interrupted after its results were written: "
                                       f"{out} is complete\n")
    assert not (out / "RUNNING").exists()
