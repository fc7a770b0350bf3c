"""Faults while running (issue 5): what a user relies on when hardware misbehaves.

Each test injects one fault into the paper's experiment on the rigid-rod plant
and asserts the behaviour a user would count on. Bounds were measured first
(values in the comments) and set with a margin.
"""

import numpy as np
import pytest

import lindelta as ld
from lindelta import kinematics


ROBOT = ld.RobotParams.paper()
HELIX = ld.Helix.paper()


def ctc(robot=ROBOT, **kw):
    return ld.ComputedTorque(ld.MassSplitModel(robot, 0.5), 1500, 200, **kw)


def rmse(res):
    e = res.task_error
    return np.sqrt((e ** 2).mean(axis=0))


class Recorder:
    """Wraps a controller and records what it is given (forces the Python loop)."""

    def __init__(self, inner):
        self.inner = inner
        self.q, self.qd, self.integral = [], [], []

    def __call__(self, t, q, qd, ref):
        self.q.append(np.array(q))
        self.qd.append(np.array(qd))
        f = self.inner(t, q, qd, ref)
        if hasattr(self.inner, "integral"):
            self.integral.append(self.inner.integral.copy())
        return f

    def reset(self):
        self.inner.reset()
        self.q, self.qd, self.integral = [], [], []


# --------------------------------------------------------------------------- #
# actuator saturation and anti-windup

def test_force_limit_never_exceeded_and_pid_integral_bounded():
    # N: the unlimited PID needs up to 40 N; holding the platform needs 2.2, 2.1 and
    # 4.3 N, so slider 3 stays saturated and an unprotected integral winds up
    limit = 3.5
    pid = Recorder(ld.PID(2500, 200, 350, force_limit=limit))
    # the 3.5 N robot cannot hold its platform: it sags far from the path, which
    # is what this test studies, so the tracking bound is lifted
    res = ld.simulate(ld.RigidRodPlant(ROBOT), pid, HELIX, 3.0, force_limit=limit,
                      max_tracking_error=np.inf)
    assert np.abs(res.f).max() <= limit + 1e-12
    # it does saturate (otherwise the test shows nothing)
    assert (np.abs(res.f) >= limit - 1e-9).mean() > 0.05
    integ = np.array(pid.integral)
    # what an integrator without anti-windup would hold: the running integral of e
    dt = np.diff(res.t, prepend=0.0)
    naive = np.cumsum(res.joint_error * dt[:, None], axis=0)
    assert np.abs(integ).max() < 0.5 * np.abs(naive).max()
    # bounded: the integral term alone never exceeds the force limit by much
    assert np.abs(integ @ pid.inner.ki.T).max() < 3 * limit


def test_ctc_force_limit_is_respected_by_both_engines():
    limit = 20.0
    out = []
    for engine in ("compiled", "python"):
        res = ld.simulate(ld.RigidRodPlant(ROBOT), ctc(force_limit=limit), HELIX, 2.0,
                          engine=engine)
        assert np.abs(res.f).max() <= limit + 1e-12
        out.append(res.f)
    np.testing.assert_allclose(out[0], out[1], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- #
# sensors

def test_quantisation_noise_delay_dropout_reach_the_controller_as_specified():
    res_q = 1e-5
    sensor = ld.SensorModel(quantization=res_q, delay=2, dropout=0.2, seed=7)
    rec = Recorder(ctc())
    res = ld.simulate(ld.RigidRodPlant(ROBOT), rec, HELIX, 0.5, sensor=sensor)
    qm = np.array(rec.q)
    # quantised to the encoder resolution
    np.testing.assert_allclose(qm / res_q, np.round(qm / res_q), atol=1e-6)
    _, drop = sensor.streams(res.t.size)
    kept = np.flatnonzero(~drop)
    # delay: a kept sample at tick k is the true state of tick k - 2, quantised
    k = kept[kept >= 2]
    np.testing.assert_allclose(qm[k], np.round(res.q[k - 2] / res_q) * res_q, atol=1e-12)
    # dropout: a dropped sample repeats the previous measurement
    d = np.flatnonzero(drop)
    assert d.size > 0.1 * res.t.size
    np.testing.assert_array_equal(qm[d], qm[d - 1])


def test_noise_is_seeded_and_ctc_still_tracks():
    s1 = ld.SensorModel(position_noise=1e-5, velocity_noise=1e-3, seed=1)
    a = ld.simulate(ld.RigidRodPlant(ROBOT), ctc(), HELIX, 10.0, sensor=s1)
    b = ld.simulate(ld.RigidRodPlant(ROBOT), ctc(), HELIX, 10.0, sensor=s1)
    c = ld.simulate(ld.RigidRodPlant(ROBOT), ctc(), HELIX, 10.0,
                    sensor=ld.SensorModel(position_noise=1e-5, velocity_noise=1e-3, seed=2))
    np.testing.assert_array_equal(a.q, b.q)
    assert np.abs(a.q - c.q).max() > 0
    clean = ld.simulate(ld.RigidRodPlant(ROBOT), ctc(), HELIX, 10.0)
    # measured: X RMSE 1.66e-5 (noise) vs 1.19e-5 (clean); Y 2.079e-3 both
    assert rmse(a)[0] < 3 * rmse(clean)[0]
    assert abs(rmse(a)[1] - rmse(clean)[1]) < 0.05 * rmse(clean)[1]


# --------------------------------------------------------------------------- #
# plant faults

def test_unknown_payload_ctc_tracks_with_bounded_error():
    """0.5 kg payload in the plant only: CTC's gravity compensation is 4.9 N short.

    Measured: max |task error| over t in [2, 10] s is 4.05 mm (Y), 0.34 mm (Z);
    with the payload known, 5 um. The error stays bounded (no drift)."""
    heavy = ROBOT.replace(m_load=0.5)
    res = ld.simulate(ld.RigidRodPlant(heavy), ctc(ROBOT), HELIX, 10.0)
    err = np.abs(res.task_error)
    late = err[res.t >= 2.0]
    assert late.max() < 6e-3
    mid = err[(res.t >= 2.0) & (res.t < 4.0)].max()
    last = err[res.t >= 8.0].max()
    assert last < 1.5 * mid  # bounded, not growing
    known = ld.simulate(ld.RigidRodPlant(heavy), ctc(heavy), HELIX, 10.0)
    assert np.abs(known.task_error[known.t >= 2.0]).max() < 2e-5


def test_rail_friction_dissipates_and_ctc_stays_bounded():
    q0 = kinematics.inverse(ROBOT, [0.0, 0.0, 0.5])
    model = ld.RigidRodModel(ROBOT)
    G = model.gravity(q0)
    plant = ld.RigidRodPlant(ROBOT, viscous=5.0, coulomb=1.0)
    plant.reset(q0, np.array([0.05, -0.03, 0.02]))
    e0 = model.energy(q0, np.array([0.05, -0.03, 0.02]))
    # E - (work done by the constant force G) can only fall when friction acts
    budget = []
    for _ in range(200):
        plant.step(G, 1)
        q, qd, _ = plant.measure()
        budget.append(model.energy(q, qd) - G @ (q - q0))
    budget = np.array(budget)
    assert np.all(np.diff(budget) <= 1e-12)
    assert budget[-1] < e0 - 1e-4
    assert np.abs(qd).max() < 0.01
    res = ld.simulate(ld.RigidRodPlant(ROBOT, viscous=5.0, coulomb=2.0), ctc(), HELIX, 10.0)
    # measured RMSE (1.28e-3, 2.56e-3, 7.7e-4) m: friction the model ignores costs accuracy
    assert np.all(rmse(res) < 5e-3)


# --------------------------------------------------------------------------- #
# failures stop the run at once, keep the samples, say when and why

class NanAfter:
    def __init__(self, inner, t_fail):
        self.inner, self.t_fail = inner, t_fail

    def __call__(self, t, q, qd, ref):
        f = self.inner(t, q, qd, ref)
        return f * np.nan if t >= self.t_fail else f

    def reset(self):
        self.inner.reset()


def test_nan_controller_stops_run_and_keeps_samples():
    with pytest.raises(ld.SimulationError) as err:
        ld.simulate(ld.RigidRodPlant(ROBOT), NanAfter(ctc(), 0.5), HELIX, 2.0)
    msg = str(err.value)
    assert "non-finite force" in msg and "t = 0.5 s" in msg
    part = err.value.result
    assert part is not None and not part.complete
    assert part.t.size == 501 and part.t[-1] == pytest.approx(0.5)
    assert np.isfinite(part.q).all()
    # on_failure="return" gives the same partial result without raising
    res = ld.simulate(ld.RigidRodPlant(ROBOT), NanAfter(ctc(), 0.5), HELIX, 2.0,
                      on_failure="return")
    assert not res.complete and res.t.size == 501 and res.message == msg


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_diverging_plant_stops_with_time_and_cause(engine):
    # a destabilising "controller": positive feedback on the error drives the
    # sliders apart until the rods can no longer close the loop
    bad = ld.PID(np.diag([1e5, 1e5, 1e5]), 0.0, 0.0)
    heavy_push = ld.Hold((0.15, 0.0, 0.4))  # far off the start point: a violent step
    with pytest.raises(ld.SimulationError) as err:
        ld.simulate(ld.RigidRodPlant(ROBOT), bad, heavy_push, 2.0, engine=engine)
    msg = str(err.value)
    assert "diverged" in msg or "failed" in msg
    assert "t = " in msg
    part = err.value.result
    assert not part.complete and 1 < part.t.size < 2001
