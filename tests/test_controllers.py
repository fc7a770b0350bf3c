"""Controllers: the computed-torque law (eq. 8) and the joint PID, by hand."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import sample_points
from lindelta import (PID, ComputedTorque, JointReference, MassSplitModel, ParameterError,
                      RigidRodModel)
from lindelta import kinematics as kin

KP3 = np.array([[1500.0, 80.0, -20.0], [80.0, 1400.0, 35.0], [-20.0, 35.0, 1600.0]])
KV3 = np.array([[200.0, -5.0, 3.0], [-5.0, 180.0, 7.0], [3.0, 7.0, 220.0]])


def state_and_ref(robot, rng):
    p = sample_points(robot, rng, 1)[0]
    q = kin.inverse(robot, p)
    qd = rng.normal(0.0, 0.3, 3)
    ref = JointReference(q + rng.normal(0.0, 0.01, 3), qd + rng.normal(0.0, 0.05, 3),
                         rng.normal(0.0, 1.0, 3))
    return q, qd, ref


@pytest.mark.parametrize("make", [lambda r: MassSplitModel(r, 0.5), RigidRodModel])
def test_ctc_is_inverse_dynamics_of_the_commanded_acceleration(robot, rng, make):
    """Drake style: the output equals the model's inverse dynamics of
    qdd_d + Kv (qd_d - qd) + Kp (q_d - q), computed here by hand."""
    model = make(robot)
    ctc = ComputedTorque(model, KP3, KV3)
    for _ in range(10):
        q, qd, ref = state_and_ref(robot, rng)
        a = ref.qdd + KV3 @ (ref.qd - qd) + KP3 @ (ref.q - q)
        expected = model.inverse(q, qd, a)
        f = ctc(0.0, q, qd, ref)
        assert np.allclose(f, expected, rtol=1e-13, atol=1e-11)
        # on its own model the commanded acceleration is obtained exactly
        assert np.allclose(model.forward(q, qd, f), a, rtol=1e-11, atol=1e-10)


def test_ctc_force_limit_clips(robot, rng):
    model = RigidRodModel(robot)
    q, qd, ref = state_and_ref(robot, rng)
    free = ComputedTorque(model, KP3, KV3)(0.0, q, qd, ref)
    lim = 0.5 * np.abs(free).max()
    clipped = ComputedTorque(model, KP3, KV3, force_limit=lim)(0.0, q, qd, ref)
    assert np.allclose(clipped, np.clip(free, -lim, lim), rtol=0, atol=1e-12)


def test_pid_against_hand_computation_with_integral():
    kp = np.array([2500.0, 2000.0, 3000.0])
    ki, kd = 200.0, 350.0
    pid = PID(kp, ki, kd)
    times = [0.0, 0.001, 0.0025, 0.004, 0.0041]
    rng = np.random.default_rng(3)
    integral = np.zeros(3)
    t_prev = None
    for t in times:
        q, qd = rng.normal(0.0, 0.01, 3), rng.normal(0.0, 0.1, 3)
        ref = JointReference(rng.normal(0.0, 0.01, 3), rng.normal(0.0, 0.1, 3), np.zeros(3))
        e, ed = ref.q - q, ref.qd - qd
        dt = 0.0 if t_prev is None else t - t_prev     # backward Euler, first call adds nothing
        integral = integral + e * dt
        t_prev = t
        f_hand = kp * e + ki * integral + kd * ed
        assert np.allclose(pid(t, q, qd, ref), f_hand, rtol=1e-13, atol=1e-13)
    assert np.abs(integral).max() > 0
    # reset: integral gone, next call is a first call again (pure PD of this error)
    pid.reset()
    ref = JointReference(np.full(3, 0.01), np.zeros(3), np.zeros(3))
    assert np.allclose(pid(7.0, np.zeros(3), np.zeros(3), ref), kp * 0.01, rtol=1e-14)
    assert np.allclose(pid(7.002, np.zeros(3), np.zeros(3), ref),
                       kp * 0.01 + ki * 0.01 * 0.002, rtol=1e-14)


def test_pid_anti_windup_freezes_the_saturated_component():
    pid = PID(2500.0, 200.0, 0.0, force_limit=5.0)
    e = np.array([0.01, -0.01, 1e-4])          # 25 N, -25 N (saturated), 0.25 N
    ref = JointReference(e, np.zeros(3), np.zeros(3))
    integral = np.zeros(3)
    for k, t in enumerate([0.0, 0.01, 0.02, 0.03]):
        f = pid(t, np.zeros(3), np.zeros(3), ref)
        if k:
            integral[2] += e[2] * 0.01
        assert np.allclose(f, [5.0, -5.0, 2500 * e[2] + 200 * integral[2]], rtol=1e-13)
    assert np.allclose(pid.integral, integral, rtol=1e-13, atol=1e-18)


def test_gain_forms_give_the_same_law(robot, rng):
    model = MassSplitModel(robot)
    q, qd, ref = state_and_ref(robot, rng)
    forms = [(1500.0, 200.0), ([1500.0] * 3, [200.0] * 3), (1500.0 * np.eye(3), 200.0 * np.eye(3))]
    out = [ComputedTorque(model, kp, kv)(0.0, q, qd, ref) for kp, kv in forms]
    for f in out[1:]:
        assert np.array_equal(f, out[0])
    pforms = [(2500.0, 200.0, 350.0), ([2500.0] * 3, [200.0] * 3, [350.0] * 3),
              (2500.0 * np.eye(3), 200.0 * np.eye(3), 350.0 * np.eye(3))]
    outs = []
    for kp, ki, kd in pforms:
        pid = PID(kp, ki, kd)
        pid(0.0, q, qd, ref)
        outs.append(pid(0.001, q, qd, ref))
    for f in outs[1:]:
        assert np.array_equal(f, outs[0])


BAD_GAINS = [0.0, -1.0, [1.0, -1.0, 1.0], [1.0, 0.0, 1.0],
             [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]],      # symmetric, eigenvalue -1
             [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],      # not symmetric
             [1.0, 2.0], float("nan"), "stiff"]


@pytest.mark.parametrize("bad", BAD_GAINS, ids=range(len(BAD_GAINS)))
def test_non_positive_definite_gains_raise(robot, bad):
    model = MassSplitModel(robot)
    with pytest.raises(ParameterError, match="kp"):
        ComputedTorque(model, bad, 200.0)
    with pytest.raises(ParameterError, match="kv"):
        ComputedTorque(model, 1500.0, bad)
    with pytest.raises(ParameterError, match="kp"):
        PID(bad, 200.0, 350.0)


def test_pid_integral_and_derivative_gains_may_be_zero_not_negative():
    PID(2500.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match="ki"):
        PID(2500.0, -1.0, 350.0)
    with pytest.raises(ParameterError, match="kd"):
        PID(2500.0, 200.0, [350.0, -1.0, 350.0])
