"""The simulation loop: a digital controller with zero-order hold on a plant.

Timing (one place owns it): the controller runs at ``control_rate``; at tick
k (t_k = k / control_rate, k = 0..N with N = duration * control_rate) the loop

1. reads the plant (q, qd, p) and logs it,
2. passes it through the sensor model (delay, dropout, noise, quantisation),
3. asks the controller for f_k with the reference at t_k,
4. clips f_k to the actuator limit and holds it for ``n_sub`` physics steps,
   where ``n_sub = physics_dt`` divides the control period exactly
   (a period that the physics step does not divide is refused).

The sample at t_N is logged and its force computed but not applied.

Two engines run this same loop: a Python loop that works with any plant and
controller, and a compiled loop (numba) for the analytic plant with the
built-in controllers. Both call the same per-sample kernels
(:mod:`lindelta._kernels`); ``tests/test_simulation.py`` checks that they
agree to 1e-12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _kernels as K
from ._jit import kernel
from .controllers import PID, ComputedTorque, JointReference, as_force_limit
from .errors import ParameterError, SimulationError
from .kinematics import inverse
from .trajectories import check_points, joint_reference_points


# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class SensorModel:
    """What the controller measures instead of the true joint state.

    Parameters
    ----------
    position_noise : float, m       std of white Gaussian noise on q
    velocity_noise : float, m/s     std of white Gaussian noise on qd
    quantization : float, m         encoder resolution (0: none); q is rounded to it
    delay : int                     measurement delay in control periods
    dropout : float in [0, 1)       probability that a sample is lost (the
                                    last measurement is held)
    seed : int                      seed of the noise and dropout streams
    """

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    quantization: float = 0.0
    delay: int = 0
    dropout: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ("position_noise", "velocity_noise", "quantization"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"sensor.{name} must be a finite number >= 0, got {v!r}")
        if isinstance(self.delay, bool) or not isinstance(self.delay, int) or self.delay < 0:
            raise ParameterError(f"sensor.delay must be an integer >= 0 (control periods), "
                                 f"got {self.delay!r}")
        if not (isinstance(self.dropout, (int, float)) and 0 <= self.dropout < 1):
            raise ParameterError(f"sensor.dropout must be a probability in [0, 1), got {self.dropout!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"sensor.seed must be an integer >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        return (self.position_noise == 0 and self.velocity_noise == 0 and self.quantization == 0
                and self.delay == 0 and self.dropout == 0)

    def streams(self, n: int):
        """Pre-drawn noise (n, 6) and dropout mask (n,) for n samples."""
        rng = np.random.default_rng(self.seed)
        noise = np.zeros((n, 6))
        if self.position_noise > 0:
            noise[:, :3] = rng.normal(0.0, self.position_noise, (n, 3))
        if self.velocity_noise > 0:
            noise[:, 3:] = rng.normal(0.0, self.velocity_noise, (n, 3))
        drop = np.zeros(n, dtype=np.bool_)
        if self.dropout > 0:
            drop = rng.random(n) < self.dropout
            drop[0] = False
        return noise, drop


@kernel(inline=True)
def sense(q_log, qd_log, k, delay, drop, noise, quant, prev):
    """Measured (q, qd) at tick k from the logged true states (k - delay).

    ``prev`` (6,) holds the last measurement and is updated in place."""
    if drop[k] and k > 0:
        return prev[:3].copy(), prev[3:].copy()
    j = k - delay
    if j < 0:
        j = 0
    q = q_log[j] + noise[k, :3]
    qd = qd_log[j] + noise[k, 3:]
    if quant > 0.0:
        for i in range(3):
            q[i] = np.round(q[i] / quant) * quant
    prev[:3] = q
    prev[3:] = qd
    return q, qd


# --------------------------------------------------------------------------- #
@dataclass
class SimResult:
    """Time series of one closed-loop run. Arrays have one row per control tick.

    Attributes
    ----------
    t : (N,) s
    q, qd : (N, 3) true slider positions (m) and velocities (m/s)
    q_ref, qd_ref, qdd_ref : (N, 3) joint references
    p, p_ref : (N, 3) platform position and its reference, m
    f : (N, 3) actuator force applied after tick k (the last one is not applied), N
    extra : dict of (N,) arrays (plant diagnostics, e.g. constraint residual)
    complete : bool, False if the run stopped early (``message`` says why)
    meta : dict describing the run (plant, controller, timing)
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    f: np.ndarray
    extra: dict = field(default_factory=dict)
    complete: bool = True
    message: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def joint_error(self) -> np.ndarray:
        """q_ref - q, (N, 3), m."""
        return self.q_ref - self.q

    @property
    def task_error(self) -> np.ndarray:
        """p_ref - p, (N, 3), m."""
        return self.p_ref - self.p

    def head(self, n: int) -> "SimResult":
        """The first n samples (used to keep what was simulated before a failure)."""
        cut = {k: getattr(self, k)[:n] for k in
               ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "p", "p_ref", "f")}
        return SimResult(**cut, extra={k: v[:n] for k, v in self.extra.items()},
                         complete=self.complete, message=self.message, meta=dict(self.meta))


# --------------------------------------------------------------------------- #
#: Largest number of physics steps per control period, and of control periods
#: per run (a run keeps its time series in memory).
MAX_SUBSTEPS = 1e5
MAX_TICKS = 10_000_000


def substeps(control_rate: float, physics_dt: float) -> int:
    """Physics steps per control period; refuses a step that does not divide it."""
    try:
        control_rate = float(control_rate)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"control_rate must be a number (Hz), got {control_rate!r}") from None
    if not (math.isfinite(control_rate) and control_rate > 0):
        raise ParameterError(f"control_rate must be > 0 Hz, got {control_rate!r}")
    period = 1.0 / control_rate
    ratio = period / physics_dt
    if not ratio <= MAX_SUBSTEPS:
        raise ParameterError(
            f"the physics step {physics_dt:.9g} s is too small for the control period "
            f"{period:.9g} s: {ratio:.3g} steps per period, at most {MAX_SUBSTEPS:g} allowed")
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ParameterError(
            f"the control period 1/control_rate = {period:.9g} s is not a whole multiple of the "
            f"physics step {physics_dt:.9g} s (ratio {ratio:.9g}); choose a control rate or "
            f"physics step so that the step divides the period")
    return n


def start_state(robot, start, q_ref0, qd_ref0):
    """Initial (q, qd) of the plant.

    ``start`` is ``"paper"`` (at rest at (0, 0, z_min), docs/conventions.md), ``"reference"``
    (on the reference, moving with it), or a platform position (3,) at rest.
    """
    if isinstance(start, str):
        if start == "paper":
            return inverse(robot, np.array([0.0, 0.0, robot.z_min])), np.zeros(3)
        if start == "reference":
            return q_ref0.copy(), qd_ref0.copy()
        raise ParameterError(f"start must be 'paper', 'reference' or a point [x, y, z] (m), "
                             f"got {start!r}")
    p0 = np.asarray(start, dtype=float)
    if p0.shape != (3,) or not np.isfinite(p0).all():
        raise ParameterError(f"start point must be 3 finite numbers [x, y, z] in m, got {start!r}")
    return inverse(robot, p0), np.zeros(3)


def simulate(plant, controller, trajectory, duration: float, control_rate: float = 1000.0,
             start="paper", sensor: SensorModel | None = None, force_limit=None,
             check_workspace: bool = True, engine: str = "auto",
             on_failure: str = "raise") -> SimResult:
    """Run ``controller`` on ``plant`` along ``trajectory`` for ``duration`` s.

    Parameters
    ----------
    plant : a plant (see :mod:`lindelta.plants`)
    controller : callable ``(t, q, qd, ref) -> f`` with ``reset()``
    trajectory : object with ``evaluate(t) -> (p, pd, pdd)``
    duration : float, s, > 0 and a whole number of control periods
    control_rate : float, Hz
    start : "paper" | "reference" | (3,) platform position at rest
    sensor : SensorModel or None (ideal measurement)
    force_limit : None, float or (3,), N: actuator saturation of the applied force
    check_workspace : check the whole reference path before simulating
    engine : "auto" (compiled when plant and controller allow), "python", "compiled"
    on_failure : "raise" (SimulationError carrying the partial result) or "return"

    Returns
    -------
    SimResult
    """
    try:
        duration = float(duration)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"duration must be a number (s), got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be > 0 s, got {duration!r}")
    if engine not in ("auto", "python", "compiled"):
        raise ParameterError(f"engine must be 'auto', 'python' or 'compiled', got {engine!r}")
    if on_failure not in ("raise", "return"):
        raise ParameterError(f"on_failure must be 'raise' or 'return', got {on_failure!r}")
    n_sub = substeps(control_rate, plant.physics_dt)
    period = 1.0 / float(control_rate)
    if not duration / period <= MAX_TICKS:
        raise ParameterError(f"duration {duration} s is {duration / period:.3g} control periods; "
                             f"at most {MAX_TICKS:,} allowed in one run (the time series is "
                             f"kept in memory)")
    n_ticks = int(round(duration / period))
    if n_ticks < 1 or abs(n_ticks * period - duration) > 1e-9 * max(1.0, duration):
        raise ParameterError(f"duration {duration} s is not a whole number of control periods "
                             f"({period:.9g} s)")
    sensor = sensor or SensorModel()
    fmax_act = as_force_limit(force_limit)
    robot = plant.robot

    n = n_ticks + 1
    t = np.arange(n) * period
    p_ref, pd_ref, pdd_ref = trajectory.evaluate(t)
    if check_workspace:
        check_points(robot, t, p_ref)
    q_ref, qd_ref, qdd_ref = joint_reference_points(robot, t, p_ref, pd_ref, pdd_ref)
    q0, qd0 = start_state(robot, start, q_ref[0], qd_ref[0])
    noise, drop = sensor.streams(n)

    res = SimResult(t=t, q=np.full((n, 3), np.nan), qd=np.full((n, 3), np.nan),
                    q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref,
                    p=np.full((n, 3), np.nan), p_ref=p_ref, f=np.full((n, 3), np.nan))
    res.meta = {"plant": plant.settings(), "controller": repr(controller),
                "control_rate_hz": float(control_rate), "physics_dt_s": plant.physics_dt,
                "substeps": n_sub, "duration_s": n_ticks * period,
                "start": start if isinstance(start, str) else list(map(float, start)),
                "sensor": sensor.__dict__.copy(),
                "force_limit_n": None if force_limit is None else fmax_act.tolist()}

    compiled_ok = (hasattr(plant, "_compiled_loop") and getattr(plant, "compiled_available", True)
                   and type(controller) in (ComputedTorque, PID))
    if engine == "compiled" and not compiled_ok:
        raise ParameterError("engine='compiled' needs a plant with a compiled loop (rigid-rod, "
                             "mujoco) and a built-in ComputedTorque or PID controller")
    use_compiled = compiled_ok and engine != "python"
    res.meta["engine"] = "compiled" if use_compiled else "python"

    controller.reset()
    if use_compiled:
        ctx = LoopContext.build(controller, res, sensor, noise, drop, fmax_act)
        plant.reset(q0, qd0)
        k_done, message, extra = plant._compiled_loop(ctx, n_sub)
        res.extra.update(extra)
        ctx.write_back(controller, res, k_done)
    else:
        k_done, message = _run_python(plant, controller, res, q0, qd0, n_sub, sensor,
                                      noise, drop, fmax_act)
    res.meta["plant_summary"] = plant.summary()
    if message:
        out = res.head(k_done)
        out.complete = False
        out.message = message
        if on_failure == "raise":
            raise SimulationError(message, result=out)
        return out
    return res


# status codes of the loops
ST_OK, ST_NAN_FORCE, ST_DIVERGED = 0, 1, 2


def _status_message(status, res, k):
    if status == ST_OK:
        return ""
    tk = res.t[min(k, len(res.t) - 1)]
    if status == ST_NAN_FORCE:
        return (f"controller returned a non-finite force at t = {tk:.6g} s "
                f"(f = {res.f[k].tolist() if k < len(res.f) else 'nan'}); run stopped")
    return (f"plant diverged at t = {tk:.6g} s: the state left the workspace (no forward "
            f"kinematics, singular Jacobian or non-finite state); run stopped")


def _run_python(plant, controller, res, q0, qd0, n_sub, sensor, noise, drop, fmax_act):
    plant.reset(q0, qd0)
    prev = np.zeros(6)
    n = res.t.size
    quant = float(sensor.quantization)
    delay = int(sensor.delay)
    for k in range(n):
        q, qd, p = plant.measure()
        res.q[k], res.qd[k], res.p[k] = q, qd, p
        diag = plant.sample_diagnostics()
        for key, val in diag.items():
            if key not in res.extra:
                res.extra[key] = np.full(n, np.nan)
            res.extra[key][k] = val
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(p).all()):
            return k, _status_message(ST_DIVERGED, res, k)
        qm, qdm = sense(res.q, res.qd, k, delay, drop, noise, quant, prev)
        ref = JointReference(res.q_ref[k], res.qd_ref[k], res.qdd_ref[k])
        f = np.asarray(controller(res.t[k], qm, qdm, ref), dtype=float)
        if f.shape != (3,) or not np.isfinite(f).all():
            res.f[k] = f if f.shape == (3,) else np.nan
            return k + 1, _status_message(ST_NAN_FORCE, res, k)
        f = K.saturate(f, fmax_act)
        res.f[k] = f
        if k == n - 1:
            break
        failure = plant.step(f, n_sub)
        if failure:
            tk = res.t[k + 1]
            return k + 1, f"plant failed at t = {tk:.6g} s: {failure}; run stopped"
    return n, ""


def _readonly_zeros(n):
    z = np.zeros(n)
    z.setflags(write=False)
    return z


# placeholders with the numba types of a model's packed robot and coefficients
# (read-only arrays), so CTC and PID share one compiled loop
_RO_ZEROS_17, _RO_ZEROS_5 = _readonly_zeros(17), _readonly_zeros(5)


class LoopContext:
    """Everything the compiled loops need besides the plant, as plain arrays.

    ``ctrl`` is (kind, rp, coef, g1, g2, g3, fmax_c): kind 0 is computed torque
    with g1 = Kp, g2 = Kv; kind 1 is PID with g1, g2, g3 = Kp, Ki, Kd.
    ``state`` (10,) holds the sensor's last measurement (0:6), the PID
    integral (6:9) and the time of the previous control call (9).
    """

    def __init__(self, ctrl, refs, sensor, logs, fmax_act, state):
        self.ctrl, self.refs, self.sensor, self.logs = ctrl, refs, sensor, logs
        self.fmax_act, self.state = fmax_act, state

    @classmethod
    def build(cls, controller, res, sensor, noise, drop, fmax_act):
        if isinstance(controller, ComputedTorque):
            ctrl = (0, controller._rp, controller._coef, controller.kp, controller.kv,
                    np.zeros((3, 3)), controller.force_limit)
        else:
            ctrl = (1, _RO_ZEROS_17, _RO_ZEROS_5, controller.kp, controller.ki, controller.kd,
                    controller.force_limit)
        refs = (res.t, res.q_ref, res.qd_ref, res.qdd_ref)
        sens = (noise, drop, float(sensor.quantization), int(sensor.delay))
        logs = (res.q, res.qd, res.p, res.f)
        return cls(ctrl, refs, sens, logs, fmax_act, np.zeros(10))

    def write_back(self, controller, res, k_done):
        if isinstance(controller, PID):
            controller.integral = self.state[6:9].copy()
            controller._t_prev = float(res.t[max(k_done - 1, 0)])


@kernel(inline=True)
def control_tick(k, ctrl, refs, sens, logs, fmax_act, state):
    """One control tick of the compiled loops, after the true state of tick k
    has been logged: sensor model, control law, saturation, force log.
    Returns (f, status)."""
    kind, rp_c, coef_c, g1, g2, g3, fmax_c = ctrl
    t, q_ref, qd_ref, qdd_ref = refs
    noise, drop, quant, delay = sens
    q_log, qd_log, p_log, f_log = logs
    prev = state[0:6]
    qm, qdm = sense(q_log, qd_log, k, delay, drop, noise, quant, prev)
    if kind == 0:
        f = K.ctc_command(rp_c, coef_c, g1, g2, fmax_c, qm, qdm, q_ref[k], qd_ref[k], qdd_ref[k])
    else:
        dtc = 0.0 if k == 0 else t[k] - state[9]
        f, new = K.pid_command(g1, g2, g3, fmax_c, qm, qdm, q_ref[k], qd_ref[k], state[6:9], dtc)
        state[6:9] = new
    state[9] = t[k]
    if not np.all(np.isfinite(f)):
        f_log[k] = f
        return f, ST_NAN_FORCE
    f = K.saturate(f, fmax_act)
    f_log[k] = f
    return f, ST_OK


@kernel
def closed_loop_rigid(plant_args, dt, n_sub, q0, qd0, ctrl, refs, sens, logs, fmax_act, state):
    """The loop of :func:`simulate`, compiled, on the analytic plant.
    Returns (number of samples done, status, final q, final qd)."""
    rp_pl, coef_pl, visc, coul, veps = plant_args
    q_log, qd_log, p_log, f_log = logs
    n = q_log.shape[0]
    q = q0.copy()
    qd = qd0.copy()
    for k in range(n):
        p, st = K.fk(rp_pl, q)
        q_log[k] = q
        qd_log[k] = qd
        p_log[k] = p
        if st != K.OK or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return k, ST_DIVERGED, q, qd
        f, st = control_tick(k, ctrl, refs, sens, logs, fmax_act, state)
        if st != ST_OK:
            return k + 1, st, q, qd
        if k == n - 1:
            break
        qn, qdn, st = K.rk4_steps(rp_pl, coef_pl, q, qd, f, dt, n_sub, visc, coul, veps)
        if st != K.OK:
            return k + 1, ST_DIVERGED, q, qd
        q, qd = qn, qdn
    return n, ST_OK, q, qd


def warm_up(plants=("rigid-rod",)) -> None:
    """Compile (or load from numba's on-disk cache) the kernels of the
    compiled loops with the built-in controllers, by a 10-ms run of each.

    Call it in a parent process before starting worker processes: the workers
    then load the cached code instead of each compiling it, and never write
    the cache at the same time.
    """
    from .dynamics import MassSplitModel
    from .params import RobotParams
    from .plants import make_plant
    from .trajectories import Helix

    robot = RobotParams.paper()
    for name in plants:
        for ctrl in (ComputedTorque(MassSplitModel(robot), 1500.0, 200.0),
                     PID(2500.0, 200.0, 350.0)):
            simulate(make_plant(name, robot), ctrl, Helix.paper(), 0.01)
