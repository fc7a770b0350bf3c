"""The controllers beyond the paper, each against the property that defines
it (docs/controllers.md), on the paper's robot and on a printer-sized one,
and each with a second computation that shows the test can fail."""

from __future__ import annotations

import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics as kin
from lindelta.controllers import (CONTROLLERS, ADRC, ESOPDPlus, PDFeedforward,
                                  PDGravity, SlidingMode, TaskSpaceCTC)
from lindelta.dynamics import MassSplitModel, RigidRodModel
from lindelta.errors import ParameterError
from lindelta.plants import make_plant
from lindelta.trajectories import Helix, Hold

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
PAPER = ld.RobotParams.paper()
ROBOTS = {"paper": (PAPER, Helix.paper()),
          "printer": (PRINTER, Helix(r0=0.02, z0=0.28, v=0.01))}
KP = np.array([1500.0, 1200.0, 1800.0])
KV = np.array([200.0, 150.0, 250.0])


def set_points(robot):
    zc = 0.5 * (robot.z_min + robot.z_max)
    return np.array([[0.0, 0.0, zc], [0.03, -0.02, robot.z_min + 0.02],
                     [-0.02, 0.04, robot.z_max - 0.02]])


def run(robot, ctrl, traj, duration, rate=1000.0, plant=None, **kw):
    plant = plant or make_plant("rigid-rod", robot, physics_dt=1.0 / rate)
    return ld.simulate(plant, ctrl, traj, duration, control_rate=rate, **kw)


def zoh_linear(t, x0, v0, ref, kp, kv):
    """Error of a double integrator whose acceleration is the held command
    a_k = r''_k + Kv (r'_k - v_k) + Kp (r_k - x_k) (the ideal digital loop)."""
    r, rd, rdd = ref
    T = t[1] - t[0]
    x, v = x0.copy(), v0.copy()
    out = np.empty((t.size, 3))
    for k in range(t.size):
        out[k] = r[k] - x
        a = rdd[k] + kv * (rd[k] - v) + kp * (r[k] - x)
        x, v = x + T * v + 0.5 * T * T * a, v + T * a
    return out


# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("name", list(ROBOTS))
def test_pd_gravity_has_no_steady_state_error_under_gravity(name):
    """From rest 10 mm away, PD + G(q) reaches each set point to below 1e-6 m
    within 3 s (measured: ~1e-15 m); the same PD without G stops short by
    millimetres (Kp e = G), so the test sees a wrong or missing G."""
    robot, _ = ROBOTS[name]
    for p in set_points(robot):
        ctrl = PDGravity(RigidRodModel(robot), omega_n=30.0, zeta=1.0)
        start = p + np.array([0.006, 0.008, 0.0])
        res = run(robot, ctrl, Hold(point=p), 3.0, start=start)
        err = np.linalg.norm(res.task_error, axis=1)
        assert abs(err[0] - 0.01) < 1e-12
        assert err[-1] < 1e-6, (p, err[-1])
        pd_only = run(robot, ld.PID(ctrl.kp, 0.0, ctrl.kv), Hold(point=p), 3.0, start=start)
        # the PD's offset is the static deflection Kp e = G(q) (linearised)
        e_pred = np.linalg.solve(ctrl.kp, RigidRodModel(robot).gravity(kin.inverse(robot, p)))
        e_pd = pd_only.joint_error[-1]
        assert np.linalg.norm(e_pd) > 1e-3
        assert np.linalg.norm(e_pd - e_pred) < 0.2 * np.linalg.norm(e_pred)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_pd_feedforward_tracks_exactly_on_its_own_model(name):
    """Started on the reference, on a plant equal to its model, PD +
    feedforward tracks the helix to below 1e-7 m (measured 3.3e-9 m paper,
    1.1e-8 m printer, at 1 kHz). The feedforward sampled at t_k instead of
    the middle of the hold misses by O(T): above 1e-7 m on the paper's robot,
    and halving with T."""
    robot, helix = ROBOTS[name]
    model = RigidRodModel(robot)
    res = run(robot, PDFeedforward(model, omega_n=30.0, zeta=1.0), helix, 10.0,
              start="reference")
    assert res.complete and np.abs(res.task_error).max() < 1e-7
    if name == "paper":
        e = {}
        for rate in (1000.0, 2000.0):
            c = PDFeedforward(model, omega_n=30.0, zeta=1.0, hold_compensation=False)
            e[rate] = np.abs(run(robot, c, helix, 2.0, rate, start="reference")
                             .task_error).max()
        assert e[1000.0] > 1e-7
        assert 1.8 < e[1000.0] / e[2000.0] < 2.2


@pytest.mark.parametrize("name", list(ROBOTS))
def test_task_space_ctc_gives_the_task_space_error_dynamics(name):
    """On its own plant from the paper's start (25 mm error), the platform's error
    follows p_e'' + Kv p_e' + Kp p_e = 0 with task-space gains, to within the
    zero-order hold: against the exact response of the held command, measured
    1.2e-6 (10 kHz) and 5.8e-7 (20 kHz) of max |e|, first order in T. The
    joint-space CTC with the same gains misses it by 3e-2."""
    robot, helix = ROBOTS[name]
    model = RigidRodModel(robot)
    dev = {}
    for rate in (10000.0, 20000.0):
        res = run(robot, TaskSpaceCTC(model, KP, KV), helix, 0.3, rate)
        e = res.task_error
        pd0 = np.linalg.solve(kin.jacobian(robot, res.p[0]), res.qd[0])
        pred = zoh_linear(res.t, res.p[0], pd0, helix.evaluate(res.t), KP, KV)
        assert np.abs(e).max() > 0.005                 # a real initial error
        dev[rate] = np.abs(e - pred).max() / np.abs(e).max()
    assert dev[20000.0] < 1e-5, dev
    assert 1.7 < dev[10000.0] / dev[20000.0] < 2.3
    res = run(robot, ld.ComputedTorque(model, KP, KV), helix, 0.3, 20000.0)
    pd0 = np.linalg.solve(kin.jacobian(robot, res.p[0]), res.qd[0])
    pred = zoh_linear(res.t, res.p[0], pd0, helix.evaluate(res.t), KP, KV)
    assert np.abs(res.task_error - pred).max() / np.abs(res.task_error).max() > 1e-3


def sliding_run(robot, helix, k, duration=3.0):
    """SMC with a model that does not know a 0.5 kg payload; returns the run,
    the controller, s (N, 3) and the model error bound D (3,) along the run."""
    true = RigidRodModel(robot.replace(m_load=0.5))
    model = RigidRodModel(robot)
    ctrl = SlidingMode(model, k, kp=8000.0, kv=420.0)          # Lambda 20, k/phi 400
    res = run(robot.replace(m_load=0.5), ctrl, helix, duration, on_failure="return")
    e, ed = res.joint_error, res.qd_ref - res.qd
    s = ed + ctrl.lam * e
    D = np.zeros(3)
    for j in range(0, res.t.size - 1, 3):
        q, qd = res.q[j], res.qd[j]
        Mt, ct, Gt = true.terms(q, qd)
        Mm, cm, Gm = model.terms(q, qd)
        a = res.qdd_ref[j] + ctrl.lam * ed[j] + np.clip(ctrl.beta * s[j], -ctrl.k, ctrl.k)
        d = np.linalg.solve(Mt, Mm @ a + cm + Gm - ct - Gt) - a
        D = np.maximum(D, np.abs(d))
    return res, ctrl, s, D


@pytest.mark.parametrize("name", list(ROBOTS))
def test_sliding_mode_stays_in_its_boundary_layer_with_an_unknown_payload(name):
    """With 0.5 kg the model does not know, the model error in joint
    accelerations D (computed along the run from the two models) stays
    below k = 40 m/s^2 (measured 16-24); each s_i then enters |s_i| <= phi
    before the theory's bound t_r = (|s_i(0)| - phi) / (k - D) and stays
    there (measured max |s| / phi after t_r: 0.69 paper, 0.33 printer). With
    k = 4 m/s^2, below D, it leaves the layer (the printer loses the
    robot)."""
    robot, helix = ROBOTS[name]
    res, ctrl, s, D = sliding_run(robot, helix, 40.0)
    assert res.complete
    assert np.allclose(ctrl.lam, 20.0) and np.allclose(ctrl.phi, 0.1)
    assert (D < ctrl.k).all() and D.max() > 5.0
    t_r = np.maximum(np.abs(s[0]) - ctrl.phi, 0.0) / (ctrl.k - D)
    for i in range(3):
        after = res.t >= t_r[i] + 1e-3                      # + one control period
        assert np.abs(s[after, i]).max() <= ctrl.phi[i], (i, np.abs(s[after, i]).max())
    # the error is then bounded by the layer: |e| -> phi / Lambda = 5 mm
    late = res.t > 1.0
    assert np.abs(res.joint_error[late]).max() < ctrl.phi.max() / ctrl.lam.min()
    res4, c4, s4, D4 = sliding_run(robot, helix, 4.0, duration=1.0)
    assert (D4 > c4.k).any()
    # it leaves the layer (or loses the robot altogether)
    assert not res4.complete or np.abs(s4[res4.t > 0.5]).max() > c4.phi.max()


def test_sliding_mode_chattering_is_reported_as_force_total_variation():
    """Thinner layers chatter more: the force's total variation per second
    (compare's metric) grows as phi shrinks, with the same k."""
    from lindelta.compare.metrics import force_tv_per_s
    robot, helix = ROBOTS["paper"]
    tv = []
    for kv in (120.0, 420.0, 2020.0):                    # k/phi = 100, 400, 2000
        c = SlidingMode(RigidRodModel(robot), 40.0, kp=20.0 * (kv - 20.0), kv=kv)
        res = run(robot.replace(m_load=0.5), c, helix, 2.0)
        tv.append(force_tv_per_s(res))
    assert tv[0] < tv[1] < tv[2]


@pytest.mark.parametrize("name", list(ROBOTS))
def test_adrc_rejects_an_unknown_constant_force(name):
    """5 N on rail 1, unknown to the controller: ADRC returns to the set
    point with zero steady-state error (measured 2e-15 m paper, 1e-12 m
    printer, after 3 s); PD + gravity compensation, without an observer,
    keeps the static deflection Kp e = 5 N."""
    robot, _ = ROBOTS[name]
    p = np.array([0.01, 0.01, 0.5 * (robot.z_min + robot.z_max)])
    f_ext = np.array([5.0, 0.0, 0.0])
    ctrl = ADRC(30.0, 150.0, 1.0, MassSplitModel(robot))
    res = run(robot, ctrl, Hold(point=p), 3.0, start=p, external_force=f_ext)
    err = np.linalg.norm(res.task_error, axis=1)
    assert err.max() > 1e-3                                 # the force did push it
    assert err[-1] < 1e-9
    pdg = PDGravity(RigidRodModel(robot), omega_n=30.0, zeta=1.0)
    res = run(robot, pdg, Hold(point=p), 3.0, start=p, external_force=f_ext)
    e_pred = np.linalg.solve(pdg.kp, -f_ext)
    assert np.linalg.norm(res.joint_error[-1] - e_pred) < 0.2 * np.linalg.norm(e_pred)


def test_eso_pd_plus_is_ctc_on_a_perfect_model_and_keeps_its_error_dynamics():
    """Perfect model: ESO-PD+ and CTC give the same run to 1e-5 of max |e|
    (measured 6.8e-6; the observer sees nothing to estimate). The paper's
    mass-split model on the rigid-rod plant: after the first 0.5 s CTC's joint
    error leaves e'' + Kv e' + Kp e = 0 by 6.9e-6 m, ESO-PD+ by 4.8e-7 m
    (omega_o = 200 rad/s), halving as omega_o doubles."""
    robot, helix = ROBOTS["paper"]
    perfect = RigidRodModel(robot)
    ctc = run(robot, ld.ComputedTorque(perfect, KP, KV), helix, 1.0)
    eso = run(robot, ESOPDPlus(perfect, KP, KV, omega_o=200.0), helix, 1.0)
    scale = np.abs(ctc.joint_error).max()
    assert np.abs(eso.joint_error - ctc.joint_error).max() / scale < 1e-5

    def deviation(ctrl):
        res = run(robot, ctrl, helix, 1.5)
        pred = zoh_linear(res.t, res.q[0], res.qd[0], (res.q_ref, res.qd_ref, res.qdd_ref),
                          KP, KV)
        return np.abs(res.joint_error - pred)[res.t > 0.5].max()

    paper = MassSplitModel(robot, 0.5)
    d_ctc = deviation(ld.ComputedTorque(paper, KP, KV))
    d200 = deviation(ESOPDPlus(paper, KP, KV, omega_o=200.0))
    d400 = deviation(ESOPDPlus(paper, KP, KV, omega_o=400.0))
    assert d_ctc > 3e-6
    assert d200 < d_ctc / 10
    assert 1.6 < d200 / d400 < 2.4


# --------------------------------------------------------------------------- #
def test_gains_from_natural_frequency_and_damping():
    """omega_n, zeta give Kp = omega_n^2, Kv = 2 zeta omega_n (CTC, task CTC,
    ESO-PD+), the paper's gains are zeta = 200 / (2 sqrt(1500)) = 2.58, and
    the force-gain controllers scale them by the model's mass matrix."""
    from lindelta.controllers._gains import damping, design_point
    m = MassSplitModel(PAPER)
    wn, z = np.sqrt(1500.0), 200.0 / (2 * np.sqrt(1500.0))
    assert abs(z - 2.582) < 1e-3
    for cls in (ld.ComputedTorque, TaskSpaceCTC, ESOPDPlus):
        a, b = cls(m, omega_n=wn, zeta=z), cls(m, 1500.0, 200.0)
        assert np.allclose(a.kp, b.kp) and np.allclose(a.kv, b.kv)
    w, zz = damping(1500.0, 200.0)
    assert np.allclose(w, wn) and np.allclose(zz, z)
    pdg = PDGravity(m, omega_n=30.0, zeta=0.7)
    M0 = m.mass_matrix(design_point(PAPER))
    assert np.allclose(pdg.kp, 900.0 * M0) and np.allclose(pdg.kv, 42.0 * M0)
    smc = SlidingMode(m, 40.0, omega_n=40.0, zeta=1.25)     # roots 20 and 80
    assert np.allclose(smc.lam, 20.0) and np.allclose(smc.beta, 80.0)
    assert np.allclose(smc.phi, 0.5)


@pytest.mark.parametrize("kwargs, key, words", [
    ({"kp": 1500.0, "kv": 200.0, "omega_n": 30.0, "zeta": 1.0}, "omega_n", "not both"),
    ({"omega_n": 30.0, "zeta": -0.2}, "zeta", "negative damping ratio"),
    ({"omega_n": 30.0}, "zeta", "zeta is needed too"),
    ({"kp": 1500.0}, "kv", "kv is needed too"),
    ({}, "kp", "requires: kp, kv"),
])
def test_bad_gain_pairs_are_refused_with_the_reason(kwargs, key, words):
    for cls in (ld.ComputedTorque, PDGravity, TaskSpaceCTC, ESOPDPlus):
        with pytest.raises(ParameterError, match=words) as exc:
            cls(MassSplitModel(PAPER), **kwargs)
        assert exc.value.keys == (key,)


def test_unstable_observer_and_sliding_gains_are_refused():
    with pytest.raises(ParameterError, match="omega_o must be >= omega_c") as exc:
        ADRC(omega_c=50.0, omega_o=40.0, model=MassSplitModel(PAPER))
    assert exc.value.keys == ("omega_o",)
    with pytest.raises(ParameterError, match=r"omega_o must be >= omega_n = sqrt\(Kp\)"):
        ESOPDPlus(MassSplitModel(PAPER), 1500.0, 200.0, omega_o=30.0)
    with pytest.raises(ParameterError, match="damping ratio .* >= 1 for sliding mode"):
        SlidingMode(MassSplitModel(PAPER), 40.0, omega_n=40.0, zeta=0.7)
    with pytest.raises(ParameterError, match="zeta .*must be > 0"):
        ADRC(zeta=0.0, model=MassSplitModel(PAPER))


def test_config_files_choose_either_gain_pair(tmp_path):
    """Every new controller loads from a config; both gain pairs, or neither,
    are refused naming the file and key; an unknown type lists the known."""
    from lindelta.config import load_experiment, run_experiment
    from lindelta.errors import ConfigError
    base = "[plant]\ntype = 'rigid-rod'\n[simulation]\nduration = 0.05\n[controller]\n"
    bodies = {"pd-gravity": "omega_n = 30.0\nzeta = 1.0\n",
              "pd-feedforward": "kp = 2000.0\nkv = 100.0\n",
              "task-ctc": "omega_n = 38.7\nzeta = 2.58\nmodel = 'rigid-rod'\n",
              "sliding-mode": "k = 40.0\nkp = 8000.0\nkv = 420.0\n",
              "adrc": "omega_c = 30.0\nomega_o = 150.0\n",
              "eso-pd": "kp = 1500.0\nkv = 200.0\nomega_o = 200.0\n",
              "ctc": "omega_n = 38.7\nzeta = 2.58\n"}
    for name, body in bodies.items():
        f = tmp_path / f"{name}.toml"
        f.write_text(base + f"type = '{name}'\n" + body)
        res = run_experiment(load_experiment(f))
        assert res.complete and np.isfinite(res.f).all()
    f = tmp_path / "both.toml"
    f.write_text(base + "type = 'ctc'\nkp = 1500.0\nkv = 200.0\nomega_n = 30.0\nzeta = 1.0\n")
    with pytest.raises(ConfigError, match=r"both.toml: \[controller\] omega_n: .*not both"):
        load_experiment(f)
    f.write_text(base + "type = 'adrc'\nomega_c = 80.0\nomega_o = 60.0\n")
    with pytest.raises(ConfigError, match=r"\[controller\] omega_o: must be >= omega_c"):
        load_experiment(f)
    f.write_text(base + "type = 'eso-pd'\nomega_n = 30.0\nzeta = -1.0\n")
    with pytest.raises(ConfigError, match=r"\[controller\] zeta: .*negative damping"):
        load_experiment(f)
    f.write_text(base + "type = 'sliding-mod'\n")
    with pytest.raises(ConfigError, match="did you mean 'sliding-mode'") as exc:
        load_experiment(f)
    for name in CONTROLLERS:
        assert repr(name) in str(exc.value)


@pytest.mark.parametrize("name", ["pd-gravity", "pd-feedforward", "task-ctc", "sliding-mode",
                                  "adrc", "eso-pd"])
def test_compiled_and_python_engines_agree(name):
    """The compiled law and the same law run as Python give the same run."""
    import lindelta._jit as J
    ctrl = CONTROLLERS[name].example(PAPER)
    a = run(PAPER, ctrl, Helix.paper(), 0.2, engine="compiled")
    law = type(ctrl).law
    if not J.JIT_ENABLED:
        pytest.skip("JIT disabled")

    class Py:
        def __init__(self, c):
            self.c = c

        def reset(self):
            self.c.reset()

        def __call__(self, t, q, qd, ref):
            f = np.empty(3)
            law.py_func(float(t), q, qd, ref[0], ref[1], ref[2], self.c.params, self.c.state, f)
            return f

    b = run(PAPER, Py(ctrl), Helix.paper(), 0.2, engine="python")
    assert np.allclose(a.f, b.f, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- #
# The laws by hand: each output against the formula of docs/controllers.md,
# assembled here from the model's own M, c, G and, for the task-space law,
# from J and h taken by finite differences of the inverse kinematics alone.
KP33 = np.array([[1500.0, 80.0, -20.0], [80.0, 1400.0, 35.0], [-20.0, 35.0, 1600.0]])
KV33 = np.array([[200.0, -5.0, 3.0], [-5.0, 180.0, 7.0], [3.0, 7.0, 220.0]])  # symmetric, as required


def _ik_derivatives(robot, p, pd, step=1e-5):
    """J = dIK/dp by central differences and h = d^2/ds^2 IK(p + s pd) at
    s = 0 (so qd = J pd and qdd = J pdd + h), without lindelta's Jacobian."""
    J = np.empty((3, 3))
    for j in range(3):
        dp = np.zeros(3)
        dp[j] = step
        J[:, j] = (kin.inverse(robot, p + dp) - kin.inverse(robot, p - dp)) / (2 * step)
    s = 1e-3 / max(np.linalg.norm(pd), 1e-12)
    h = (kin.inverse(robot, p + s * pd) - 2 * kin.inverse(robot, p)
         + kin.inverse(robot, p - s * pd)) / s ** 2
    return J, h


def _state(robot, rng):
    zc = 0.5 * (robot.z_min + robot.z_max)
    p = np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02),
                  zc + rng.uniform(-0.02, 0.02)])
    p_d = p + rng.normal(0.0, 0.003, 3)
    pd, pd_d, pdd_d = rng.normal(0.0, 0.1, 3), rng.normal(0.0, 0.1, 3), rng.normal(0.0, 1.0, 3)
    q, q_d = kin.inverse(robot, p), kin.inverse(robot, p_d)
    J, h = _ik_derivatives(robot, p, pd)
    J_d, h_d = _ik_derivatives(robot, p_d, pd_d)
    ref = ld.JointReference(q_d, J_d @ pd_d, J_d @ pdd_d + h_d)
    return (p, pd, J, h), (p_d, pd_d, pdd_d), q, J @ pd, ref


@pytest.mark.parametrize("name", list(ROBOTS))
def test_pd_feedforward_law_by_hand(name, rng):
    """f = M(q_a) qdd_a + c(q_a, qd_a) + G(q_a) + Kp e + Kv e' with full 3x3
    gains, M, c, G from the independent Lagrangian reference
    (tests/reference_lagrange.py) and (q_a, qd_a, qdd_a) the reference: at
    the first call the reference itself; at a later call T after it, with
    the hold compensation, the reference carried to the middle of the hold,
    t + T/2, with qd_d, qdd_d and the jerk (qdd_d - qdd_d,prev) / T. A wrong
    index in the scratch array, a term at q instead of the reference, or a
    missing or doubled half period moves f by far more than the tolerance."""
    from reference_lagrange import Reference

    robot, _ = ROBOTS[name]
    ref_dyn = Reference(robot)

    def inverse(q, qd, qdd):
        return ref_dyn.mass_matrix(q) @ qdd + ref_dyn.coriolis(q, qd) + ref_dyn.gravity(q)

    def pd(q, qd, ref):
        return KP33 @ (ref.q - q) + KV33 @ (ref.qd - qd)

    T = 1e-3
    for _ in range(3):
        ctrl = PDFeedforward(RigidRodModel(robot), KP33, KV33)
        plain = PDFeedforward(RigidRodModel(robot), KP33, KV33, hold_compensation=False)
        _, _, q, qd, ref = _state(robot, rng)
        f0 = ctrl(0.0, q, qd, ref)
        scale = np.abs(f0).max()
        assert np.allclose(f0, inverse(ref.q, ref.qd, ref.qdd) + pd(q, qd, ref),
                           rtol=0, atol=1e-9 * scale)
        at_q = inverse(q, qd, ref.qdd) + pd(q, qd, ref)
        assert np.abs(at_q - f0).max() > 1e-4     # the reference's terms, not the state's
        plain(0.0, q, qd, ref)
        # a call T later, on a reference that moved on
        _, _, q1, qd1, ref1 = _state(robot, rng)
        h = 0.5 * T
        jerk = (ref1.qdd - ref.qdd) / T
        qa = ref1.q + h * ref1.qd + h * h / 2 * ref1.qdd + h ** 3 / 6 * jerk
        qda = ref1.qd + h * ref1.qdd + h * h / 2 * jerk
        qdda = ref1.qdd + h * jerk
        f1 = ctrl(T, q1, qd1, ref1)
        want = inverse(qa, qda, qdda) + pd(q1, qd1, ref1)
        assert np.allclose(f1, want, rtol=0, atol=1e-9 * np.abs(want).max())
        unshifted = inverse(ref1.q, ref1.qd, ref1.qdd) + pd(q1, qd1, ref1)
        assert np.abs(unshifted - f1).max() > 1e-3 * np.abs(want).max()
        assert np.allclose(plain(T, q1, qd1, ref1), unshifted, rtol=0,
                           atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("name", list(ROBOTS))
def test_task_space_ctc_law_by_hand(name, rng):
    """f = M (J a_p + h) + c + G with a_p = pdd_d + Kv (pd_d - pd) + Kp (p_d - p),
    full 3x3 task-space gains, J and h from differences of the inverse
    kinematics. The law recovers (p_d, pd_d, pdd_d) from the joint reference;
    the hand computation uses the task-space values the reference was made of."""
    robot, _ = ROBOTS[name]
    model = MassSplitModel(robot)
    ctrl = TaskSpaceCTC(model, KP33, KV33)
    for _ in range(5):
        (p, pd, J, h), (p_d, pd_d, pdd_d), q, qd, ref = _state(robot, rng)
        a_p = pdd_d + KV33 @ (pd_d - pd) + KP33 @ (p_d - p)
        expected = model.inverse(q, qd, J @ a_p + h)
        f = ctrl(0.0, q, qd, ref)
        assert np.allclose(f, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
        # the same gains applied in joint space give another force
        joint = model.inverse(q, qd, ref.qdd + KV33 @ (ref.qd - qd) + KP33 @ (ref.q - q))
        assert np.abs(joint - f).max() > 1e-3 * np.abs(expected).max()
