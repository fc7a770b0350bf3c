"""`lindelta identify` on hostile logs (issue 18): each is refused with one
line on stderr and exit status 2, writes nothing, or is fitted right; never
a traceback, a numpy warning, a NaN in report.json or a robot file from a
fit that explains nothing."""

import json

import numpy as np
import pytest

from lindelta.identification import estimation as S
from identification_common import PRINTER, noisy_log, simulated_run


from cli_common import run  # noqa: E402


def refused(code, err, *words):
    """Exit 2, exactly one line on stderr (no traceback, no RuntimeWarning)."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lindelta: error: "), err
    for w in words:
        assert w in lines[0], (w, err)
    assert "np.float64" not in err and "RobotParams." not in err, err


@pytest.fixture(scope="module")
def printer_log():
    res, true, fr = simulated_run("printer", "rigid-rod")
    return noisy_log(res), true, fr


@pytest.fixture
def robot_toml(tmp_path):
    rb = PRINTER.to_dict()
    path = tmp_path / "printer.toml"
    path.write_text("[robot]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in rb.items())
                    + "\n")
    return path


def identify(capsys, tmp_path, log_path, robot_toml, *extra):
    out = tmp_path / "id"
    code, so, err = run(capsys, ["identify", str(log_path), "--out", str(out), "--robot",
                                 str(robot_toml), *extra])
    return code, so, err, out


def strict_load(path):
    def bad(name):
        raise AssertionError(f"{path}: bare {name} (not strict JSON)")
    return json.loads(path.read_text(), parse_constant=bad)


@pytest.mark.parametrize("kind", ["zero", "flipped", "random"])
def test_forces_that_are_not_the_robots(capsys, tmp_path, robot_toml, printer_log, kind):
    """A force channel not recorded (all 0), sign-flipped, or noise: before,
    exit 0 with every mass 0 +- 0 kg, a NaN in report.json and a robot file
    that loads."""
    log, _, _ = printer_log
    rng = np.random.default_rng(3)
    f = {"zero": 0.0 * log.f, "flipped": -log.f,
         "random": rng.normal(0.0, np.abs(log.f).std(), log.f.shape)}[kind]
    S.write_log(tmp_path / "log.csv", log.t, log.q, f)
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    words = ("not recorded",) if kind == "zero" else ("does not fit the robot",)
    refused(code, err, "log.csv", *words)
    assert not out.exists()


def test_forces_in_millinewtons(capsys, tmp_path, robot_toml, printer_log):
    """f in mN under f*_n: before, masses 1000 times too large, exit 0."""
    log, _, _ = printer_log
    S.write_log(tmp_path / "log.csv", log.t, log.q, 1000.0 * log.f)
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    refused(code, err, "does not fit the robot", "times the robot file's", "mN")
    assert not out.exists()


def test_a_fit_at_the_bound_is_not_a_robot(printer_log):
    """The library says the same: no RobotParams error about a mass of
    -1e-20; with strict=False the problems are returned, not hidden."""
    log, _, _ = printer_log
    bad = S.Log(log.t, log.q, -log.f, "flipped.csv")
    with pytest.raises(S.LogDoesNotFitError, match="puts .* at 0 kg"):
        S.identify(bad, PRINTER)
    ident = S.identify(bad, PRINTER, strict=False)
    assert ident.fit["problems"] and ident.robot.m_l >= 0.0


def test_jittered_time_stamps(capsys, tmp_path, robot_toml, printer_log):
    """Time stamps jittered by up to 0.8 % of the step (inside the 1 %
    tolerance): before, m_P 0.089 kg against 0.135 (-34 %), no warning; the
    log is now resampled onto a uniform grid, and the report says so."""
    log, true, _ = printer_log
    rng = np.random.default_rng(0)
    dt = np.median(np.diff(log.t))
    t = log.t + 0.008 * dt * rng.uniform(-0.5, 0.5, log.t.size)
    assert np.abs(np.diff(t) - dt).max() > 0.0075 * dt
    S.write_log(tmp_path / "log.csv", t, log.q, log.f)
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    assert code == 0 and err == "", err
    rep = strict_load(out / "report.json")
    mP = rep["parameters"]["m_P"]["value"]
    assert mP == pytest.approx(true.m_p + true.m_load, rel=0.01)
    assert rep["parameters"]["m_l"]["value"] == pytest.approx(true.m_l, rel=0.02)
    assert rep["settings"]["resampled"] is True
    assert "resampled onto a uniform grid" in (out / "report.md").read_text()


def test_two_time_columns(capsys, tmp_path, robot_toml, printer_log):
    """Both t (here a doubled clock) and t_s: before, t was used silently."""
    log, _, _ = printer_log
    rows = np.column_stack([2 * log.t, log.t, log.q, log.f])
    p = tmp_path / "log.csv"
    np.savetxt(p, rows, delimiter=",", fmt="%.12g", comments="",
               header="t,t_s,q1_m,q2_m,q3_m,f1_n,f2_n,f3_n")
    code, so, err, out = identify(capsys, tmp_path, p, robot_toml)
    refused(code, err, "'t' and 't_s'", "ambiguous")
    assert not out.exists()


def test_the_documented_minimum_of_samples(capsys, tmp_path, robot_toml, printer_log):
    """Exactly 200 samples: before, an IndexError; now refused, saying how
    long a log the filter and the fit need."""
    log, _, _ = printer_log
    S.write_log(tmp_path / "log.csv", log.t[:200], log.q[:200], log.f[:200])
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    refused(code, err, "log.csv", "longer log")
    # 0.5 s: the edges fit, the fit does not: the message gives the length needed
    S.write_log(tmp_path / "log.csv", log.t[:500], log.q[:500], log.f[:500])
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    refused(code, err, "log.csv", "a log of at least")
    assert not out.exists()


def test_a_tiny_cutoff(capsys, tmp_path, robot_toml, printer_log):
    """--cutoff 1e-6: before, a LinAlgError traceback."""
    log, _, _ = printer_log
    S.write_log(tmp_path / "log.csv", log.t, log.q, log.f)
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml,
                                  "--cutoff", "1e-6")
    refused(code, err, "cutoff 1e-06 Hz is too low", "give a cut-off above")
    assert not out.exists()


def test_a_device_or_a_huge_file_is_read_bounded(capsys, tmp_path, robot_toml, monkeypatch):
    """/dev/zero was read whole until the memory ran out: the read stops at
    MAX_LOG_BYTES (here lowered to 1 MiB) and the message gives the size."""
    monkeypatch.setattr(S, "MAX_LOG_BYTES", 2 ** 20)
    code, so, err, out = identify(capsys, tmp_path, "/dev/zero", robot_toml)
    refused(code, err, "/dev/zero", "more than 1 MiB", "not a regular file")
    big = tmp_path / "big.csv"
    big.write_text("t,q1,q2,q3,f1,f2,f3\n" + "0.001,0.1,0.1,0.1,1,1,1\n" * 60000)
    code, so, err, out = identify(capsys, tmp_path, big, robot_toml)
    refused(code, err, "big.csv: the log is 1.373 MiB; at most 1 MiB")
    monkeypatch.setattr(S, "MAX_SAMPLES", 1000)
    code, so, err, out = identify(capsys, tmp_path, "/dev/null", robot_toml)
    refused(code, err, "empty")
    small = tmp_path / "small.csv"
    small.write_text("t,q1,q2,q3,f1,f2,f3\n" + "0.001,0.1,0.1,0.1,1,1,1\n" * 1001)
    code, so, err, out = identify(capsys, tmp_path, small, robot_toml)
    refused(code, err, "1,001 samples; at most 1,000")


def test_messages_name_plain_numbers(tmp_path, printer_log):
    """Before: 't = np.float64(0.5)'."""
    log, _, _ = printer_log
    t = log.t.copy()
    t[500] = t[498]
    with pytest.raises(Exception) as ei:
        S.check_log(S.Log(t, log.q, log.f, "x.csv"))
    msg = str(ei.value)
    assert "np." not in msg and f"t = {float(t[499]):.9g} s then {float(t[500]):.9g} s" in msg
    f = log.f.copy()
    f[321, 1] = np.nan
    with pytest.raises(Exception) as ei:
        S.check_log(S.Log(log.t, log.q, f, "x.csv"))
    assert "np." not in str(ei.value) and "t = 0.321 s" in str(ei.value)


def test_report_is_strict_json(capsys, tmp_path, robot_toml, printer_log):
    """report.json has no bare NaN or Infinity: a figure that is undefined is
    null (before: NaN where the peak force was 0)."""
    from lindelta.io import strict_json

    assert json.loads(strict_json({"a": float("nan"), "b": [float("inf"), 1.0]})) == \
        {"a": None, "b": [None, 1.0]}
    log, _, _ = printer_log
    S.write_log(tmp_path / "log.csv", log.t, log.q, log.f)
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    assert code == 0 and err == "", err
    rep = strict_load(out / "report.json")
    assert rep["holdout_rmse_away_from_reversals_relative_to_peak"] > 0


def test_forces_that_stop_before_the_held_out_part(capsys, tmp_path, robot_toml, printer_log):
    """Forces recorded only in the first 70 % of the log: the held-out part
    has nothing to validate on (before: a RuntimeWarning and a NaN error)."""
    log, _, _ = printer_log
    f = log.f.copy()
    f[int(0.7 * f.shape[0]):] = 0.0
    S.write_log(tmp_path / "log.csv", log.t, log.q, f)
    code, so, err, out = identify(capsys, tmp_path, tmp_path / "log.csv", robot_toml)
    refused(code, err, "held-out part", "is 0")
    assert not out.exists()


def test_not_a_log_from_python():
    """identify('log.csv', robot) from Python: before, an AttributeError."""
    from lindelta.errors import ParameterError

    with pytest.raises(ParameterError, match="log must be a .*Log .*got str"):
        S.identify("log.csv", PRINTER)
    with pytest.raises(ParameterError, match="got str"):
        S.prepare("log.csv", cutoff=-1.0)
