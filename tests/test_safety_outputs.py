"""Output directories never lose data (issue 18): the manifest
``.lindelta-output`` is trusted only inside ``--out``, names from input files
never become paths unchecked, ``--force`` removes only the files the same
command wrote (never another command's, never the command's own input), and
a command refused after it claimed ``--out`` leaves the directory as it was."""

from __future__ import annotations

from pathlib import Path

import pytest


from conftest import MINIMAL_EXPERIMENT as BASE  # noqa: E402

MARKER = ".lindelta-output"


from cli_common import run  # noqa: E402


@pytest.fixture
def base(tmp_path):
    p = tmp_path / "base.toml"
    p.write_text(BASE)
    return p


def names(d: Path) -> set:
    return {x.name for x in d.iterdir()}


# --------------------------------------------------------------------------- #
# the manifest is never trusted beyond --out

def test_malicious_marker_deletes_nothing_outside_out(tmp_path, base, capsys):
    outside = tmp_path / "victim.txt"
    outside.write_text("keep me")
    absolute = tmp_path / "abs_victim.txt"
    absolute.write_text("keep me too")
    out = tmp_path / "shared" / "out"
    out.mkdir(parents=True)
    (out / MARKER).write_text(f"results.json\n../../victim.txt\n{absolute}\n")
    code, _, err = run(capsys, ["simulate", base, "--out", out, "--force"])
    assert code == 0, err
    assert outside.read_text() == "keep me"
    assert absolute.read_text() == "keep me too"
    assert "../../victim.txt" in err and "ignored" in err  # said, one line each
    assert all(ln.startswith("lindelta: warning:") for ln in err.strip().splitlines())
    # the untrusted entries are not carried into the new manifest
    text = (out / MARKER).read_text()
    assert "victim" not in text


def test_marker_entry_that_is_a_symlink_out_is_not_followed(tmp_path, base, capsys):
    target = tmp_path / "precious.png"
    target.write_bytes(b"not a figure")
    out = tmp_path / "out"
    out.mkdir()
    (out / "trajectory.png").symlink_to(target)
    (out / MARKER).write_text("trajectory.png\n")
    code, _, err = run(capsys, ["simulate", base, "--out", out, "--force"])
    assert code == 0, err
    assert target.read_bytes() == b"not a figure"
    assert (out / "trajectory.png").is_symlink()
    assert "symbolic link" in err


COMPARE = """
[compare]
window = 0.05

[base.plant]
type = "rigid-rod"

[base.simulation]
duration = 0.2

[controllers.ctc]
type = "ctc"
kp = 1500.0
kv = 200.0

[scenarios."../../../evil"]
description = "a name that is a path"
"""


def test_compare_scenario_named_like_a_path_stays_inside_out(tmp_path, capsys):
    cfg = tmp_path / "cmp.toml"
    cfg.write_text(COMPARE)
    out = tmp_path / "a" / "b" / "c"
    code, _, err = run(capsys, ["compare", cfg, "--out", out])
    assert code == 0, err
    # nothing written above --out
    assert not list(tmp_path.rglob("*evil*.png")) or \
        all(out in p.parents for p in tmp_path.rglob("*evil*.png"))
    traces = [p for p in out.iterdir() if p.name.startswith("traces_")]
    assert len(traces) == 1 and traces[0].name.startswith("traces_evil-"), traces
    for line in (out / MARKER).read_text().splitlines()[1:]:
        name = line.split("\t")[0]
        assert "/" not in name and name not in ("", ".", ".."), line


# --------------------------------------------------------------------------- #
# --force never removes another command's files, nor the command's input

def test_plot_into_the_runs_own_directory_keeps_the_run(tmp_path, base, capsys):
    out = tmp_path / "run"
    assert run(capsys, ["simulate", base, "--out", out])[0] == 0
    before = (out / "results.json").read_bytes(), (out / "timeseries.csv").read_bytes()
    code, stdout, err = run(capsys, ["plot", out, "--out", out, "--force"])
    assert code == 0, err
    assert "wrote 4 figures" in stdout
    assert ((out / "results.json").read_bytes(), (out / "timeseries.csv").read_bytes()) == before
    assert {"trajectory.png", "forces.png", "results.json", "timeseries.csv"} <= names(out)
    # and the run can still be plotted again, and re-simulated over its figures
    assert run(capsys, ["plot", out, "--out", out, "--force"])[0] == 0
    assert run(capsys, ["simulate", base, "--out", out, "--force", "--plots"])[0] == 0
    assert {"results.json", "timeseries.csv", "trajectory.png"} <= names(out)


def test_same_command_still_removes_its_own_stale_outputs(tmp_path, base, capsys):
    out = tmp_path / "run"
    assert run(capsys, ["simulate", base, "--out", out, "--plots"])[0] == 0
    assert "forces.png" in names(out)
    assert run(capsys, ["simulate", base, "--out", out, "--force"])[0] == 0
    assert "forces.png" not in names(out)  # simulate's own figure of the earlier run


def test_calibrate_fit_into_the_plan_directory_keeps_its_measurements(tmp_path, base, capsys):
    plan = tmp_path / "plan"
    assert run(capsys, ["calibrate", "--plan", base, "--out", plan, "--poses", 25])[0] == 0
    meas = plan / "plan_full.csv"
    data = meas.read_bytes()
    code, _, err = run(capsys, ["calibrate", meas, "--config", base, "--out", plan, "--force"])
    assert code == 0, err
    assert meas.read_bytes() == data  # the input
    assert {"plan.json", "plan.md", "plan_probe.csv", "calibration.json"} <= names(plan)


def test_identify_into_the_logs_directory_keeps_the_log(tmp_path, base, capsys):
    out = tmp_path / "run"
    assert run(capsys, ["simulate", base, "--out", out,
                        "--set", "simulation.duration=3"])[0] == 0
    log = out / "timeseries.csv"
    data = log.read_bytes()
    code, _, err = run(capsys, ["identify", log, "--robot", base, "--model", "lumped",
                                "--out", out, "--force"])
    assert code == 0, err
    assert log.read_bytes() == data and (out / "results.json").exists()


def test_simulate_of_an_excitation_keeps_the_excitation(tmp_path, base, capsys):
    exc = tmp_path / "exc"
    assert run(capsys, ["excite", base, "--out", exc, "--period", 1, "--periods", 1,
                        "--starts", 1, "--iterations", 20])[0] == 0
    exp = exc / "experiment.toml"
    exp.write_text(exp.read_text() + "\n# edited by the user\n")
    kept = {n: (exc / n).read_bytes() for n in names(exc) if not n.startswith(".")}
    code, _, err = run(capsys, ["simulate", exp, "--set", "plant.type=rigid-rod",
                                "--out", exc, "--force"])
    assert code == 0, err
    for n, data in kept.items():
        assert (exc / n).read_bytes() == data, n
    assert "results.json" in names(exc)


def test_an_output_named_like_the_input_is_refused_before_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    cfg = out / "results.json"  # a config file that happens to carry an output's name
    cfg.write_text(BASE)
    (out / MARKER).write_text("results.json\n")  # ... and lindelta wrote it once
    code, _, err = run(capsys, ["simulate", cfg, "--out", out, "--force"])
    assert code == 2 and "input" in err, err
    assert cfg.read_text() == BASE
    assert "RUNNING" not in names(out)


# --------------------------------------------------------------------------- #
# refused after --out was claimed: the directory is left as it was

def _assert_untouched(out: Path):
    assert not out.exists(), sorted(names(out))


def test_mujoco_refusing_the_model_leaves_no_claimed_directory(tmp_path, base, capsys):
    out = tmp_path / "mj"
    code, _, err = run(capsys, ["simulate", base, "--set", "plant.type=mujoco",
                                "--set", "plant.ctrlrange=1e-300", "--out", out])
    assert code == 2, err
    assert "\\n" not in err and len(err.strip().splitlines()) == 1, err
    _assert_untouched(out)


def test_refused_run_into_an_earlier_run_keeps_it_as_it_was(tmp_path, base, capsys):
    out = tmp_path / "run"
    assert run(capsys, ["simulate", base, "--out", out])[0] == 0
    before = {n: (out / n).read_bytes() for n in names(out)}
    code, _, err = run(capsys, ["simulate", base, "--set", "plant.type=mujoco",
                                "--set", "plant.ctrlrange=1e-300", "--out", out, "--force"])
    assert code == 2, err
    assert {n: (out / n).read_bytes() for n in names(out)} == before


def test_cycle_with_a_payload_it_cannot_hold_leaves_no_claimed_directory(tmp_path, capsys):
    src = Path(__file__).resolve().parents[1] / "examples" / "pick_and_place.toml"
    text = "\n".join("payloads = [0.0, 500.0]" if ln.startswith("payloads") else ln
                     for ln in src.read_text().splitlines())
    cfg = tmp_path / "cycle.toml"
    cfg.write_text(text)
    out = tmp_path / "cyc"
    code, _, err = run(capsys, ["cycle", cfg, "--out", out])
    assert code == 2, err
    _assert_untouched(out)


# --------------------------------------------------------------------------- #
# Ctrl-C: what the message tells the user to do is what works

def test_ctrl_c_in_a_new_directory_is_redone_without_force(tmp_path, base, capsys,
                                                           monkeypatch):
    import lindelta.experiments.outputs as outputs

    written = outputs.write_timeseries_csv

    def ctrl_c_half_way(path, *args, **kwargs):
        written(path, *args, **kwargs)  # the CSV is written, results.json is not
        raise KeyboardInterrupt

    out = tmp_path / "new"
    with monkeypatch.context() as m:
        m.setattr(outputs, "write_timeseries_csv", ctrl_c_half_way)
        code, _, err = run(capsys, ["simulate", base, "--out", out])
    assert code == 130
    assert "--force" not in err and "run the same command again" in err, err
    assert (out / "RUNNING").exists()
    code, _, err = run(capsys, ["simulate", base, "--out", out])  # as the message says
    assert code == 0, err
    assert not (out / "RUNNING").exists()
    # a directory that held an earlier complete run does need --force (it is said so)
    with monkeypatch.context() as m:
        m.setattr(outputs, "write_timeseries_csv", ctrl_c_half_way)
        code, _, err = run(capsys, ["simulate", base, "--out", out, "--force"])
    assert code == 130 and "with --force, to redo it" in err, err
    assert run(capsys, ["simulate", base, "--out", out])[0] == 2


def test_ctrl_c_before_anything_was_written_leaves_the_directory_as_it_was(
        tmp_path, base, capsys, monkeypatch):
    import lindelta.config as config

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "new"
    monkeypatch.setattr(config, "run_experiment", ctrl_c)
    code, _, err = run(capsys, ["simulate", base, "--out", out])
    assert code == 130 and "nothing was written" in err, err
    assert not out.exists()


# --------------------------------------------------------------------------- #
# stderr: lindelta's line, not numpy's warnings beside it

@pytest.fixture
def terminal_warnings(monkeypatch):
    """Warnings shown as Python shows them on a terminal (pytest records them
    instead): formatted onto stderr."""
    import sys
    import warnings

    def to_stderr(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    monkeypatch.setattr(warnings, "showwarning", to_stderr)

def test_numpy_runtime_warnings_are_not_printed_beside_the_error(tmp_path, base, capsys,
                                                                 monkeypatch, terminal_warnings):
    import numpy as np

    import lindelta.config as config
    from lindelta.errors import SimulationError

    def overflowing_run(exp):
        np.exp(np.array([1e6]))          # RuntimeWarning: overflow encountered in exp
        np.mean(np.array([]))            # RuntimeWarning: Mean of empty slice
        raise SimulationError("the plant diverged at t = 0 s; run stopped")

    monkeypatch.setattr(config, "run_experiment", overflowing_run)
    code, _, err = run(capsys, ["simulate", base, "--out", tmp_path / "o"])
    assert code == 1
    assert err == "lindelta: error: the plant diverged at t = 0 s; run stopped\n", err


def test_warnings_of_a_successful_command_are_one_line_each(tmp_path, base, capsys,
                                                             monkeypatch, terminal_warnings):
    import warnings

    import numpy as np

    import lindelta.config as config

    real = config.run_experiment

    def run_with_warnings(exp):
        warnings.warn("a pick-and-place cycle was\nscaled to fit")
        np.exp(np.array([1e6]))
        return real(exp)

    monkeypatch.setattr(config, "run_experiment", run_with_warnings)
    code, _, err = run(capsys, ["simulate", base, "--out", tmp_path / "o"])
    assert code == 0, err
    lines = err.strip().splitlines()
    assert lines == ["lindelta: warning: a pick-and-place cycle was scaled to fit",
                     lines[1]] and lines[1].startswith("lindelta: warning: 1 floating-point "
                                                       "warning from numpy"), err


# --------------------------------------------------------------------------- #
# the library: OutputDir and safe_name

@pytest.mark.parametrize("name", ["../../../evil", "/etc/passwd", "a/b", "..", ".", "",
                                  "x\ny", "C:\\temp\\x", ".hidden", "ok-name_1.5+2"])
def test_safe_name_is_a_plain_name_and_keeps_names_apart(name):
    from lindelta.io import safe_name

    s = safe_name(name)
    assert s and "/" not in s and "\\" not in s and not s.startswith(".")
    assert all(c.isalnum() or c in "._+-" for c in s), s
    if name == "ok-name_1.5+2":
        assert s == name  # a plain name is kept as it is
    assert safe_name("a/b") != safe_name("a_b")  # two names never give one file


@pytest.mark.parametrize("name", ["../x.png", "/tmp/x.png", "a/b.png", "..", ""])
def test_outputdir_refuses_a_name_with_a_directory_part(tmp_path, name):
    from lindelta.errors import OutputError
    from lindelta.io import OutputDir

    out = OutputDir(tmp_path / "o")
    with pytest.raises(OutputError, match="plain file name|empty name"):
        out.file(name)
    out.abort()
    assert not (tmp_path / "o").exists()


def test_outputdir_never_writes_or_removes_its_inputs(tmp_path):
    from lindelta.errors import OutputError
    from lindelta.io import OutputDir, atomic_write_text

    d = tmp_path / "o"
    first = OutputDir(d, writer="cmd")
    first.start()
    atomic_write_text(first.file("a.csv"), "measured\n")
    atomic_write_text(first.file("b.txt"), "b\n")
    first.finish()
    second = OutputDir(d, force=True, writer="cmd", inputs=[d / "a.csv"])
    with pytest.raises(OutputError, match="input"):
        second.file("a.csv")
    second.start()
    atomic_write_text(second.file("c.txt"), "c\n")
    second.finish()
    assert (d / "a.csv").read_text() == "measured\n"  # its input, kept
    assert not (d / "b.txt").exists()                 # its own stale output, removed
