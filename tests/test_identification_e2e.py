"""End to end on MuJoCo (issue 10): true masses up to 20 % off Table I, a
0.3 kg payload and rail friction; the stored excitation played under the
paper's CTC, logged with 1 um quantisation and 1 % force noise; identify;
then CTC on the identified model on the paper's helix."""

import numpy as np
import pytest

import lindelta as ld
from lindelta.identification import estimation as S
from lindelta import regressor as R
from identification_common import PAPER, noisy_log, simulated_run


@pytest.fixture(scope="module")
def identified():
    res, true, fr = simulated_run("paper", "mujoco", periods=3)
    return S.identify(noisy_log(res), PAPER, "exact"), true, fr


def test_targets_masses_friction_rmse(identified):
    ident, true, fr = identified
    truth = R.physical_parameters(true, "exact", fr)
    err = np.abs(ident.theta - truth) / truth
    assert err[:3].max() < 0.02, dict(zip(ident.names, err))     # masses within 2 %
    assert err[3:].max() < 0.05, dict(zip(ident.names, err))     # friction within 5 %
    assert ident.rmse_relative < 0.02                            # held-out force RMSE


def test_ctc_on_the_identified_model(identified):
    """Helix started on the reference (the model error, not the 25 mm start
    transient, dominates): the identified model's RMSE within 10 % of the
    true model's, and below the paper's w = 0.5 model with Table I masses."""
    ident, true, fr = identified
    rmse = {}
    for name, model in (("identified", ld.RigidRodModel(ident.robot)),
                        ("true", ld.RigidRodModel(true)),
                        ("paper", ld.MassSplitModel(PAPER, 0.5))):
        plant = ld.plants.make_plant("mujoco", true, viscous=list(fr[:3]), coulomb=list(fr[3:]))
        res = ld.simulate(plant, ld.ComputedTorque(model, 1500, 200), ld.Helix.paper(),
                          duration=10.0, start="reference")
        rmse[name] = float(np.sqrt((res.task_error ** 2).sum(axis=1).mean()))
    assert abs(rmse["identified"] - rmse["true"]) <= 0.1 * rmse["true"], rmse
    assert rmse["identified"] < rmse["paper"], rmse
