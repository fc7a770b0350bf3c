"""What `identify` says about its own result (issue 18, items 6-8): the
robot is required, the held-out error away from slider reversals can tell
a wrong model, and the lumped model's mass sum is not called the total
moving mass."""

import json

import numpy as np
import pytest

from lindelta.identification import estimation as S
from lindelta import regressor as R
from identification_common import PAPER, PRINTER, noisy_log, simulated_run


from cli_common import run  # noqa: E402


def test_identify_requires_the_robot(tmp_path, capsys):
    """Before, without --robot the paper's robot was used: masses of 1e-9 kg
    on a printer's log. Now refused, naming --robot FILE, before the log is
    read."""
    res, _, _ = simulated_run("printer", "rigid-rod")
    S.write_log(tmp_path / "log.csv", res.t, res.q, res.f)
    code, so, err = run(capsys, ["identify", str(tmp_path / "log.csv"), "--out",
                                 str(tmp_path / "o")])
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and "--robot FILE" in err, err
    assert not (tmp_path / "o").exists()


def test_held_out_error_away_from_reversals_flags_a_wrong_geometry():
    """A noise-free log: overall the held-out error is 0.7 % of the peak for
    the right robot and barely moves with rods 3 % long; away from the
    reversals it is 0.02 % for the right robot and 10 times more for the
    wrong one. Both are reported."""
    res, true, fr = simulated_run("paper", "rigid-rod")
    log = S.Log(res.t, res.q, res.f, "clean")
    right = S.identify(log, PAPER)
    wrong = S.identify(log, PAPER.replace(L=PAPER.L * 1.03), strict=False)
    assert right.rmse_away_relative < 0.1 * right.rmse_relative
    assert right.rmse_away_relative < 5e-4
    assert wrong.rmse_relative < 1.5 * right.rmse_relative           # overall: hardly moves
    assert wrong.rmse_away_relative > 10 * right.rmse_away_relative  # away: flags it
    doc = right.summary()
    assert doc["holdout_rmse_away_from_reversals_relative_to_peak"] == right.rmse_away_relative
    assert len(doc["holdout_rmse_away_from_reversals_n"]) == 3
    assert "away from slider reversals" in S.report_markdown(right)


def test_cli_prints_both_errors(tmp_path, capsys):
    res, _, _ = simulated_run("printer", "rigid-rod")
    S.write_log(tmp_path / "log.csv", res.t, res.q, res.f)
    (tmp_path / "r.toml").write_text("[robot]\n" + "\n".join(
        f"{k} = {json.dumps(v)}" for k, v in PRINTER.to_dict().items()) + "\n")
    code, so, err = run(capsys, ["identify", str(tmp_path / "log.csv"), "--out",
                                 str(tmp_path / "o"), "--robot", str(tmp_path / "r.toml")])
    assert code == 0, err
    assert "% of peak (" in so and "% away from slider reversals)" in so


def test_lumped_mass_sum_is_not_the_total_moving_mass():
    """On uniform rods the lumped fit's 3 m_s_bar + m_p_bar is 9 % below the
    true 3 m_s + m_P + 6 m_l on the paper's log (the exact fit: within
    0.1 %), and it differs from the total by exactly 6 m_l (w_p - w_s)
    (docs/identification.md): it is not reported as the total."""
    res, true, fr = simulated_run("paper", "rigid-rod")
    lumped = S.identify(S.Log(res.t, res.q, res.f, "clean"), PAPER, "lumped")
    e = lumped.extra
    total = 3 * true.m_s + true.m_p + true.m_load + 6 * true.m_l
    assert "total_moving_mass_kg" not in e
    assert e["lumped_mass_sum_kg"] < 0.95 * total
    assert e["exact_fit_total_moving_mass_kg"] == pytest.approx(total, rel=1e-3)
    m = e["exact_fit_masses_kg"]
    assert e["lumped_mass_sum_kg"] == pytest.approx(
        e["exact_fit_total_moving_mass_kg"] + 6 * m["m_l"] * (e["w_p"] - e["w_s"]), rel=1e-12)
    assert "not the robot's total moving mass" in S.report_markdown(lumped)
    # its friction is biased too (the exact fit's is not)
    exact = S.identify(S.Log(res.t, res.q, res.f, "clean"), PAPER, "exact")
    assert np.abs(lumped.theta[2:] / fr - 1).max() > 0.1
    assert np.abs(exact.theta[3:] / fr - 1).max() < 0.03


if __name__ == "__main__":   # the figures docs/identification.md quotes
    res, true, fr = simulated_run("paper", "rigid-rod")
    log = S.Log(res.t, res.q, res.f, "clean")
    for name, rob in (("right robot", PAPER), ("rods 3 % long", PAPER.replace(L=PAPER.L * 1.03))):
        i = S.identify(log, rob, strict=False)
        print(f"{name}: held-out RMSE {100 * i.rmse_relative:.3g} % of the peak overall, "
              f"{100 * i.rmse_away_relative:.3g} % away from reversals; HAC bandwidth "
              f"{i.settings['hac_bandwidth_samples']} samples")
    for name, nominal in (("paper", PAPER), ("printer", PRINTER)):
        res, true, fr = simulated_run(name, "rigid-rod")
        log = S.Log(res.t, res.q, res.f, "clean")
        lumped = S.identify(log, nominal, "lumped")
        exact = S.identify(log, nominal, "exact")
        e = lumped.extra
        total = 3 * true.m_s + true.m_p + true.m_load + 6 * true.m_l
        print(f"{name}, lumped: sum {e['lumped_mass_sum_kg']:.4g} kg, true total {total:.4g} kg "
              f"({100 * (e['lumped_mass_sum_kg'] / total - 1):+.3g} %; exact fit's total "
              f"{100 * (e['exact_fit_total_moving_mass_kg'] / total - 1):+.2g} %), w_s "
              f"{e['w_s']:.2f}, w_p {e['w_p']:.2f}; friction errors lumped "
              f"{np.round(100 * (lumped.theta[2:] / fr - 1), 1)} %, exact "
              f"{np.round(100 * (exact.theta[3:] / fr - 1), 1)} %")
