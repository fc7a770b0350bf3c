"""Identification from logs (lindelta.identification.estimation): recovery
of known parameters from independently simulated runs, standard errors,
outputs, and refusal of bad logs."""

import numpy as np
import pytest

import lindelta as ld
from lindelta.config import load_robot
from lindelta.errors import ConfigError, ParameterError
from lindelta.experiments.outputs import write_timeseries_csv
from lindelta.identification import estimation as S
from lindelta import regressor as R
from identification_common import PAPER, PRINTER, noisy_log, simulated_run, excitation


def rel_err(theta, truth):
    return np.abs(theta - truth) / np.abs(truth)


@pytest.mark.parametrize("name", ["paper", "printer"])
def test_recovers_rigid_rod_plant(name):
    """A run on the analytic plant (RK4 forward dynamics, tanh Coulomb
    friction), logged with 1 um quantisation and 1 % force noise: masses
    within 2 % (the issue's target; the printer's 24 g rods are the hardest),
    friction within 3 %, and each mass within 4 standard errors."""
    res, true, fr = simulated_run(name, "rigid-rod")
    nominal = PAPER if name == "paper" else PRINTER
    ident = S.identify(noisy_log(res), nominal, "exact")
    truth = R.physical_parameters(true, "exact", fr)
    err = rel_err(ident.theta, truth)
    assert err[:3].max() < 0.02, dict(zip(ident.names, err))
    assert (np.abs(ident.theta - truth)[:3] < 4 * ident.se[:3]).all(), (ident.theta, ident.se)
    assert err[3:].max() < 0.03, dict(zip(ident.names, err))
    assert ident.cond < 100
    assert ident.rmse_relative < 0.02
    # the identified robot carries platform + payload as m_p
    assert ident.robot.m_p == pytest.approx(true.m_p + true.m_load, rel=0.01)
    assert ident.robot.m_load == 0.0


def test_noise_free_log_is_nearly_exact():
    """Without friction and noise the only error left is the filter's:
    every mass within 0.1 %."""
    res, true, _ = simulated_run("paper", "rigid-rod", friction=False)
    log = S.Log(res.t, res.q, res.f, "clean")
    ident = S.identify(log, PAPER, "exact")
    assert rel_err(ident.theta[:3], R.physical_parameters(true, "exact")[:3]).max() < 1e-3
    assert np.abs(ident.theta[3:]).max() < 0.02           # no friction found where none is


def test_standard_errors_describe_the_noise():
    """Ten noise draws: the spread of the estimates matches the reported
    standard errors (ratio within [0.5, 2] for every parameter)."""
    res, true, fr = simulated_run("paper", "rigid-rod")
    thetas, ses = [], []
    for seed in range(10):
        ident = S.identify(noisy_log(res, noise=0.05, seed=seed), PAPER, "exact")
        thetas.append(ident.theta)
        ses.append(ident.se)
    spread = np.std(thetas, axis=0, ddof=1)
    ratio = spread / np.mean(ses, axis=0)
    assert ratio.min() > 0.5 and ratio.max() < 2.0, ratio


def test_lumped_model_fits_worse_and_reports_w():
    res, true, fr = simulated_run("paper", "rigid-rod")
    log = noisy_log(res)
    exact = S.identify(log, PAPER, "exact")
    lumped = S.identify(log, PAPER, "lumped")
    assert lumped.names[:2] == ("m_s_bar", "m_p_bar")
    # the lumped structure cannot fit an exact plant as well
    assert lumped.rmse.mean() > 1.5 * exact.rmse.mean()
    e = lumped.extra
    assert set(e) >= {"w_s", "w_p", "lumped_mass_sum_kg", "exact_fit_masses_kg"}
    # w_s, w_p as defined in docs/derivations.md 7.3, from the exact fit's masses
    m = e["exact_fit_masses_kg"]
    assert e["w_s"] == pytest.approx(1 - (lumped.theta[0] - m["m_s"]) / (2 * m["m_l"]))
    assert e["w_p"] == pytest.approx((lumped.theta[1] - m["m_P"]) / (6 * m["m_l"]))
    # the identified lumped robot reproduces m_s_bar, m_p_bar in MassSplitModel
    mod = ld.MassSplitModel(lumped.robot, 0.5)
    assert mod.ms_bar == pytest.approx(lumped.theta[0])
    assert mod.mp_bar == pytest.approx(lumped.theta[1])


def test_timeseries_csv_is_a_log(tmp_path):
    """A lindelta run's timeseries.csv reads as a log, and gives the same fit."""
    res, true, fr = simulated_run("printer", "rigid-rod")
    path = tmp_path / "timeseries.csv"
    write_timeseries_csv(path, res, run="ctc", plant="rigid-rod")
    log = S.read_log(path)
    assert np.allclose(log.q, res.q, rtol=1e-11, atol=1e-13)
    assert np.allclose(log.f, res.f, rtol=1e-11, atol=1e-12)
    a = S.identify(log, PRINTER, "exact")
    b = S.identify(S.Log(res.t, res.q, res.f), PRINTER, "exact")
    assert np.allclose(a.theta, b.theta, rtol=1e-6)
    # and write_log round-trips
    S.write_log(tmp_path / "log.csv", res.t, res.q, res.f)
    c = S.read_log(tmp_path / "log.csv")
    assert np.allclose(c.f, res.f, rtol=1e-11, atol=1e-12)


def test_identified_robot_toml_loads(tmp_path):
    res, true, fr = simulated_run("paper", "rigid-rod")
    ident = S.identify(noisy_log(res), PAPER, "exact")
    path = tmp_path / "robot.toml"
    path.write_text(S.robot_toml(ident))
    rb = load_robot(path)
    assert rb.m_p == pytest.approx(ident.theta[0], rel=1e-12)
    assert rb.m_s == pytest.approx(ident.theta[1], rel=1e-12)
    assert rb.m_l == pytest.approx(ident.theta[2], rel=1e-12)
    assert rb.L == PAPER.L and rb.gravity == PAPER.gravity
    import tomllib
    doc = tomllib.loads(path.read_text())
    assert np.allclose(doc["plant"]["viscous"], ident.friction[:3])
    assert np.allclose(doc["plant"]["coulomb"], ident.friction[3:])
    md = S.report_markdown(ident)
    for n in ident.names:
        assert f"| {n} |" in md
    png = S.plot_forces(ident, tmp_path / "f.png")
    assert png.stat().st_size > 10_000


# --------------------------------------------------------------------------- #
# bad input

def _write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows) + "\n")
    return path


@pytest.fixture
def good_rows():
    res, _, _ = simulated_run("printer", "rigid-rod")
    return np.column_stack([res.t, res.q, res.f])


def test_missing_column(tmp_path, good_rows):
    p = _write(tmp_path / "a.csv", "t,q1,q2,q3,f1,f2", good_rows[:, :6])
    with pytest.raises(ConfigError, match=r"a\.csv: the log has no column 'f3'") as ei:
        S.read_log(p)
    assert ei.value.key == "f3"


def test_non_monotonic_time(tmp_path, good_rows):
    rows = good_rows.copy()
    rows[500, 0] = rows[498, 0]
    p = _write(tmp_path / "b.csv", "t,q1,q2,q3,f1,f2,f3", rows)
    with pytest.raises(ConfigError, match="not strictly increasing at sample 500"):
        S.read_log(p)


def test_nan_sample(tmp_path, good_rows):
    rows = good_rows.copy()
    rows[321, 5] = np.nan
    p = _write(tmp_path / "c.csv", "t,q1,q2,q3,f1,f2,f3", rows)
    with pytest.raises(ConfigError, match=r"sample 321 .* non-finite f"):
        S.read_log(p)


def test_too_few_samples(tmp_path, good_rows):
    p = _write(tmp_path / "d.csv", "t,q1,q2,q3,f1,f2,f3", good_rows[:150])
    with pytest.raises(ConfigError, match="only 150 samples; at least 200"):
        S.read_log(p)


def test_uneven_sampling(tmp_path, good_rows):
    rows = np.delete(good_rows, 700, axis=0)
    p = _write(tmp_path / "e.csv", "t,q1,q2,q3,f1,f2,f3", rows)
    with pytest.raises(ConfigError, match="uneven sampling"):
        S.read_log(p)


def test_missing_file_and_not_numbers(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        S.read_log(tmp_path / "nope.csv")
    (tmp_path / "x.csv").write_text("t,q1,q2,q3,f1,f2,f3\n0,a,b,c,d,e,f\n")
    with pytest.raises(ConfigError, match="not numbers"):
        S.read_log(tmp_path / "x.csv")


def test_poor_excitation_is_refused_naming_parameters():
    """The paper's helix on the paper robot barely moves rail 3 one way
    and hardly accelerates: refused, with the parameters named."""
    robot = PAPER
    plant = ld.RigidRodPlant(robot, viscous=1.0, coulomb=0.2)
    res = ld.simulate(plant, ld.ComputedTorque(ld.RigidRodModel(robot), 1500, 200),
                      ld.Helix.paper(), duration=10.0, start="reference")
    with pytest.raises(S.PoorExcitationError) as ei:
        S.identify(S.Log(res.t, res.q, res.f, "helix.csv"), robot, "exact")
    msg = str(ei.value)
    assert "helix.csv: excitation too poor" in msg and "exceeds the bound 1000" in msg
    assert ei.value.cond > 1000
    assert ei.value.parameters and set(ei.value.parameters) <= set(R.parametrisation("exact").names)
    for p in ei.value.parameters:
        assert p in msg


def test_a_hold_has_no_moving_samples():
    """A log that never moves: too few usable rail equations, refused."""
    robot = PRINTER
    res = ld.simulate(ld.RigidRodPlant(robot), ld.ComputedTorque(ld.RigidRodModel(robot), 1500, 200),
                      ld.Hold((0.0, 0.0, 0.35)), duration=2.0, start="reference")
    with pytest.raises(ConfigError, match="usable rail equations"):
        S.identify(S.Log(res.t, res.q, res.f), robot)


def test_bad_settings():
    res, _, _ = simulated_run("printer", "rigid-rod")
    log = S.Log(res.t, res.q, res.f)
    with pytest.raises(ParameterError, match="cutoff must be in"):
        S.identify(log, PRINTER, cutoff=600.0)
    with pytest.raises(ParameterError, match="model must be"):
        S.identify(log, PRINTER, model="free")
    with pytest.raises(ParameterError, match="holdout"):
        S.identify(log, PRINTER, holdout=0.9)
