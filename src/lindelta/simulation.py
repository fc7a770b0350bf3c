"""The simulation loop: a digital controller with zero-order hold on a plant.

Timing (one place owns it): the controller runs at ``control_rate``; at tick
k (t_k = k / control_rate, k = 0..N with N = duration * control_rate) the loop

1. reads the plant (q, qd, p and its diagnostics) and logs it,
2. stops the run if a slider left its stroke, the platform left the
   workspace or the tracking error exceeds the run's bound,
3. passes the state through the sensor model (delay, dropout, noise,
   quantisation),
4. asks the controller's law for f_k with the reference at t_k,
5. clips f_k to the actuator limit and holds it for ``n_sub`` physics steps,
   where the physics step divides the control period exactly (a period that
   it does not divide is refused); the force logged is the one the plant
   applied.

The sample at t_N is logged and its force computed but not applied.

There is one loop, :func:`run_ticks`. The control law and the plant's read
and step reach it as function pointers of fixed signatures
(:data:`lindelta.controllers.LAW_SIG`, :data:`lindelta.plants.READ_SIG`,
:data:`~lindelta.plants.STEP_SIG`), so it is compiled, and cached on disk,
once for every controller and plant. A controller that is a plain Python
callable runs the very same loop as Python code (``run_ticks.py_func``),
with identical results. The loop runs in chunks of ticks; between chunks it
looks for Ctrl-C (the run then stops, "interrupted at t = ...", its samples
kept and marked incomplete) and for failures an engine reports outside its
step. A chunk is at most the plant's ``chunk_ticks`` and at most
:data:`CHUNK_PHYSICS_STEPS` physics steps (one tick when a tick alone has
more), so a small physics step cannot delay the answer to Ctrl-C by more
than one chunk of bounded work. A run has at most :data:`MAX_PHYSICS_STEPS`
physics steps (refused before it starts, with the count), and one that will
take more than :data:`SLOW_RUN_S` s by the speed of its first chunk says so
(a ``UserWarning`` with the estimate) before it goes on.
"""

from __future__ import annotations

import math
import signal
import threading
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _kernels as K
from . import status as S
from ._jit import JIT_ENABLED, kernel, pointer, ready
from .controllers.base import LAW_SIG, Controller, JointReference, as_force_limit
from .errors import LindeltaError, ParameterError, SimulationError, WorkspaceError
from .kinematics import inverse
from .plants.base import READ_SIG, STEP_SIG
from .sensor import SensorModel, sense
from .trajectories import check_points, joint_reference_points

__all__ = ["simulate", "SimResult", "SensorModel", "SimulationInterrupted", "run_ticks",
           "substeps", "start_state", "warm_up", "MAX_TICKS", "MAX_SUBSTEPS",
           "MAX_PHYSICS_STEPS", "CHUNK_PHYSICS_STEPS", "DEFAULT_MAX_TRACKING_ERROR"]


class SimulationInterrupted(SimulationError):
    """The user interrupted a run (Ctrl-C); ``result`` holds the samples so far."""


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
    experiment : the :class:`lindelta.config.Experiment` the run came from
        (set by ``config.run_experiment``), or None; :meth:`save` records its
        resolved configuration

    A result writes itself (:meth:`save`: the directory ``lindelta simulate``
    writes) and draws its figures (:meth:`plot`).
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
    experiment: object = field(default=None, repr=False, compare=False)

    def save(self, directory, *, force: bool = False, plots: bool = False, zoom=None,
             experiment=None, name: str | None = None, wall_time_s: float | None = None):
        """Write the run as ``lindelta simulate`` does: ``timeseries.csv``,
        ``results.json`` (with the resolved configuration of the run's
        experiment, when it came from one) and, with ``plots``, the figures
        of :meth:`plot` as PNG files.

        Parameters
        ----------
        directory : str or Path
            An output directory (:class:`lindelta.io.OutputDir`: new or
            empty; one holding lindelta results is refused unless ``force``,
            and a file lindelta did not write is never replaced).
        force : bool
        plots : bool
            Also write ``trajectory.png``, ``joint_errors.png``,
            ``task_errors.png`` and ``forces.png``.
        zoom : (t0, t1) s, None (the last 90 % of the run) or False (no zoom column)
        experiment : Experiment, optional
            The run's experiment (default: :attr:`experiment`).
        name : str, optional
            The run's name in results.json (default: its controller type).
        wall_time_s : float, optional
            Wall time of the simulation, s (null when not given).

        Returns
        -------
        dict, the results.json document written.
        """
        return _outputs("results").save(self, directory, force=force, plots=plots, zoom=zoom,
                                        experiment=experiment, name=name,
                                        wall_time_s=wall_time_s)

    def plot(self, zoom=None, *, out=None, force: bool = False, experiment=None,
             name: str | None = None) -> dict:
        """The figures of the run (those ``lindelta simulate --plots`` writes).

        Parameters
        ----------
        zoom : (t0, t1) s, None (the last 90 % of the run) or False (no zoom column)
        out : str or Path, optional
            Also write them there as PNG files (an output directory, as for
            :meth:`save`); nothing is written without it.
        force : bool
        experiment, name : as for :meth:`save` (titles and legends)

        Returns
        -------
        dict name -> matplotlib Figure: "trajectory", "joint_errors",
        "task_errors", "forces".
        """
        return _outputs("results").plot_result(self, zoom=zoom, out=out, force=force,
                                               experiment=experiment, name=name)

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
                         complete=self.complete, message=self.message, meta=dict(self.meta),
                         experiment=self.experiment)


#: The modules that write (``results``) and draw (``plots``) a SimResult.
#: They sit a layer below this one (docs/architecture.md) and build on it,
#: so they are imported by name when a result is first saved or drawn: the
#: import graph keeps pointing one way, and importing lindelta imports
#: neither them nor matplotlib.
OUTPUT_MODULES = {"results": "lindelta.experiments.results",
                  "plots": "lindelta.experiments.plots"}


def _outputs(which: str):
    import importlib

    return importlib.import_module(OUTPUT_MODULES[which])


# --------------------------------------------------------------------------- #
#: Largest number of physics steps per control period, and of control periods
#: per run (a run keeps its time series in memory).
MAX_SUBSTEPS = 1e5
#: Largest number of physics steps of one run (control periods x steps per
#: period). The rigid-rod plant's RK4 step took 1.5 us (measured: 1e8 steps
#: in 145 s) to 7.6 us (2026-12-21, 2 cores under a load of 5.7): 25 min to 2 h.
MAX_PHYSICS_STEPS = 1e9
#: Largest number of physics steps between two looks for Ctrl-C (a chunk
#: has at least one control period, itself at most MAX_SUBSTEPS steps).
CHUNK_PHYSICS_STEPS = 20_000
#: A run expected (from its first chunk) to take longer than this, s, says so.
SLOW_RUN_S = 30.0
#: Memory a run needs per control period, bytes: its time series, sensor
#: streams and references, and the outputs written from them (measured:
#: 358 MB more peak RSS for 400,000 more periods of `lindelta simulate`).
BYTES_PER_TICK = 920
#: Largest memory one run may need, bytes; the longest run follows from it.
MAX_RUN_BYTES = 4e9
MAX_TICKS = int(MAX_RUN_BYTES // BYTES_PER_TICK)


def run_length_problem(duration: float, control_rate: float) -> str | None:
    """Why a run of ``duration`` s at ``control_rate`` Hz is too long to keep in
    memory, or None."""
    ticks = duration * control_rate
    if ticks <= MAX_TICKS:
        return None
    return (f"a run of {duration:g} s at {control_rate:g} Hz is {ticks:.3g} control periods and "
            f"would need about {ticks * BYTES_PER_TICK / 1e9:.3g} GB of memory "
            f"({BYTES_PER_TICK} bytes per period, its time series and outputs); at most "
            f"{MAX_RUN_BYTES / 1e9:g} GB ({MAX_TICKS:,} periods) are allowed: shorten the run "
            f"or lower the control rate")
#: Default bound on the platform's tracking error |p_ref - p| beyond its
#: error at t = 0, m: far above any controller's error on a task it can do,
#: far below the errors of a run that has lost the robot.
DEFAULT_MAX_TRACKING_ERROR = 0.05
#: Margin around [z_min, z_max] before the platform counts as out of the
#: workspace, as a fraction of z_max - z_min (room for overshoot).
WORKSPACE_MARGIN = 0.02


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
    try:
        p0 = np.asarray(start, dtype=float)
    except (TypeError, ValueError):
        p0 = np.full(1, np.nan)
    if p0.shape != (3,) or not np.isfinite(p0).all():
        raise ParameterError(f"start point must be 3 finite numbers [x, y, z] in m, got {start!r}",
                             keys="start")
    shown = f"[{', '.join(f'{v:.6g}' for v in p0)}] m"
    zr = robot.z_max - robot.z_min
    lo, hi = robot.z_min - WORKSPACE_MARGIN * zr, robot.z_max + WORKSPACE_MARGIN * zr
    if not lo <= p0[2] <= hi:  # the loop's own bound: the run would stop at t = 0
        raise ParameterError(f"start point {shown} is outside the workspace: z = {p0[2]:.6g} m, "
                             f"allowed {lo:.6g} to {hi:.6g} m (z_min to z_max with a "
                             f"{WORKSPACE_MARGIN:.0%} margin)", keys="start")
    try:
        q0 = inverse(robot, p0)
    except WorkspaceError as exc:
        raise ParameterError(f"start point {shown} cannot be reached: {exc}",
                             keys="start") from None
    return q0, np.zeros(3)


# --------------------------------------------------------------------------- #
# the one loop

if JIT_ENABLED:
    from numba import types as _t

    _A = _t.float64[::1]
    _A2 = _t.float64[:, ::1]
    _RUN_SIG = _t.UniTuple(_t.int64, 2)(
        _t.FunctionType(LAW_SIG), _A, _A,
        _t.FunctionType(READ_SIG), _t.FunctionType(STEP_SIG), _A, _t.int64[::1],
        _A, _A2, _A2, _A2, _A2, _A2,
        _A2, _t.boolean[::1], _t.float64, _t.int64, _A,
        _A2, _A2, _A2, _A2, _A2,
        _A, _A, _A, _t.int64, _t.int64, _t.int64)
else:  # pragma: no cover
    _RUN_SIG = None

#: law status a Python controller adapter returns when the controller's
#: output is not 3 numbers
PY_BAD_SHAPE = -(10 ** 6)


@kernel(signature=_RUN_SIG)
def run_ticks(law, cparams, cstate, read, step, pf, pi,
              t, q_ref, qd_ref, qdd_ref, p_ref, fext,
              noise, drop, quant, delay, sprev,
              q_log, qd_log, p_log, f_log, diag_log,
              fmax_act, bounds, info, k0, k1, n_sub):
    """Control ticks k0..k1-1 of a run (the module docstring says what a
    tick does). ``bounds`` = (tracking bound, z low, z high, q low of rails
    1-3, q high of rails 1-3), m. ``fext`` holds the external rail forces,
    one row per tick or one row for all.

    Returns (next tick, status): on a failure while reading the plant the
    failing sample is not part of the run (next tick = k); after the force
    is computed it is (k + 1)."""
    n = q_log.shape[0]
    f = np.empty(3)
    fs = np.empty(3)
    per_tick = fext.shape[0] > 1
    for k in range(k0, k1):
        st = read(pf, pi, q_log[k], qd_log[k], p_log[k], diag_log[k], info)
        if st != 0:
            return k, st
        pz = p_log[k, 2]
        if not (pz >= bounds[1] and pz <= bounds[2]):
            info[0] = pz
            info[1] = bounds[1]
            info[2] = bounds[2]
            return k, S.WORKSPACE
        for i in range(3):  # rail i's stroke: bounds[3 + i] .. bounds[6 + i]
            qi = q_log[k, i]
            if not (qi >= bounds[3 + i] and qi <= bounds[6 + i]):
                info[0] = i + 1
                info[1] = qi
                info[2] = bounds[3 + i]
                info[3] = bounds[6 + i]
                return k, S.STROKE
        ex = p_ref[k, 0] - p_log[k, 0]
        ey = p_ref[k, 1] - p_log[k, 1]
        ez = p_ref[k, 2] - p_log[k, 2]
        err = np.sqrt(ex * ex + ey * ey + ez * ez)
        if not err <= bounds[0]:
            info[0] = err
            info[1] = bounds[0]
            return k, S.TRACKING
        qm, qdm = sense(q_log, qd_log, k, delay, drop, noise, quant, sprev)
        st = law(t[k], qm, qdm, q_ref[k], qd_ref[k], qdd_ref[k], cparams, cstate, f)
        if st != 0:
            for i in range(3):
                f_log[k, i] = np.nan
            info[0] = st
            return k + 1, S.LAW_FAILED
        finite = True
        for i in range(3):
            if not np.isfinite(f[i]):
                finite = False
        if not finite:
            for i in range(3):
                f_log[k, i] = f[i]
            return k + 1, S.NAN_FORCE
        K.saturate_into(f, fmax_act, fs)
        if k == n - 1:
            for i in range(3):
                f_log[k, i] = fs[i]
            return n, S.OK
        st = step(pf, pi, fs, fext[k] if per_tick else fext[0], n_sub, f_log[k], info)
        if st != 0:
            return k + 1, st
    return k1, S.OK


#: largest external rail force, N (MuJoCo's bound on an applied force)
MAX_EXTERNAL_FORCE = 1e10


def _external_force(value, t):
    """The external rail forces of a run as a (1, 3) or (n, 3) array, and
    how results.json describes them."""
    what = ("external_force must be None, a number or 3 numbers (N, on the rails), or a "
            "function of the tick times t (n,) s returning (n, 3) N")
    if value is None:
        return np.zeros((1, 3)), None
    if callable(value):
        try:
            fe = np.asarray(value(t.copy()), dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{what}; the function failed on t: {exc}",
                                 keys="external_force") from None
        if fe.shape != (t.size, 3):
            raise ParameterError(f"{what}; the function returned shape {fe.shape} for "
                                 f"{t.size} ticks", keys="external_force")
        meta = f"function {getattr(value, '__qualname__', type(value).__name__)}"
    else:
        try:
            fe = np.broadcast_to(np.asarray(value, dtype=float), (3,)).reshape(1, 3).copy()
        except (TypeError, ValueError):
            raise ParameterError(f"{what}, got {value!r}", keys="external_force") from None
        meta = fe[0].tolist()
    bad = ~(np.abs(fe) <= MAX_EXTERNAL_FORCE)
    if bad.any():
        k, i = map(int, np.argwhere(bad)[0])
        raise ParameterError(f"external_force on rail {i + 1} is {fe[k, i]!r} N"
                             f"{f' at t = {t[k]:.6g} s' if fe.shape[0] > 1 else ''}; it must be "
                             f"finite and at most {MAX_EXTERNAL_FORCE:g} N in size",
                             keys="external_force")
    return np.ascontiguousarray(fe), meta


def _python_law(controller):
    """A law with the signature of :data:`LAW_SIG` around any Python callable
    ``f = controller(t, q, qd, ref)``: runs in ``run_ticks.py_func``."""
    def law(t, q, qd, qr, qdr, qddr, params, state, f):
        try:
            out = controller(t, q.copy(), qd.copy(),
                             JointReference(qr.copy(), qdr.copy(), qddr.copy()))
        except Exception as exc:  # the controller's own error: named in the message
            law.raised = exc
            return PY_BAD_SHAPE
        try:
            out = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            return PY_BAD_SHAPE
        if out.shape != (3,):
            law.bad = out.shape
            return PY_BAD_SHAPE
        f[:] = out
        return 0
    law.bad = None
    law.raised = None
    return law


class _InterruptFlag:
    """SIGINT handler for the length of a run (main thread only): Ctrl-C
    sets a flag that the loop reads between chunks."""

    def __init__(self):
        self.hit = False
        self._old = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
                return self  # the process ignores Ctrl-C (a sweep's worker): so does the run
            try:
                self._old = signal.signal(signal.SIGINT, self._handler)
            except (ValueError, OSError):  # pragma: no cover
                self._old = None
        return self

    def _handler(self, signum, frame):
        self.hit = True

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


# --------------------------------------------------------------------------- #
def simulate(plant, controller, trajectory, duration: float, control_rate: float = 1000.0,
             start="paper", sensor: SensorModel | None = None, force_limit=None,
             check_workspace: bool = True, engine: str = "auto",
             on_failure: str = "raise",
             max_tracking_error: float = DEFAULT_MAX_TRACKING_ERROR,
             external_force=None) -> SimResult:
    """Run ``controller`` on ``plant`` along ``trajectory`` for ``duration`` s.

    Parameters
    ----------
    plant : a plant (:class:`lindelta.plants.Plant`)
    controller : a :class:`lindelta.controllers.Controller`, or any callable
        ``(t, q, qd, ref) -> f`` with ``reset()``
    trajectory : object with ``evaluate(t) -> (p, pd, pdd)``
    duration : float, s, > 0 and a whole number of control periods
    control_rate : float, Hz
    start : "paper" | "reference" | (3,) platform position at rest
    sensor : SensorModel or None (ideal measurement)
    force_limit : None, float or (3,), N: actuator saturation of the applied force
    check_workspace : check the whole reference path before simulating
    engine : "auto" (compiled when the controller's law is compiled),
        "python", "compiled"
    on_failure : "raise" (SimulationError carrying the partial result) or "return"
    max_tracking_error : float, m
        The run stops, incomplete, when |p_ref - p| exceeds this bound plus
        the error at t = 0 (``inf`` disables the check).
    external_force : None, float, (3,) or callable, N
        A force along each rail that the controller does not know (a
        disturbance, a spring, a cable), applied on every plant beside the
        actuator force and never clipped by actuator limits: a constant (one
        number for the three rails, or three), or a function of the tick
        times ``t`` (n,) s returning (n, 3) N, held over each control period
        like the actuator force. Not part of the logged force ``f``.

    Returns
    -------
    SimResult
        ``complete`` is True only when the run did what was asked: every
        tick ran, no plant limit was hit, the platform stayed in the
        workspace and within the tracking bound.

    Ctrl-C during the run stops it at the end of the current chunk of ticks:
    the result so far, marked incomplete ("interrupted at t = ..."), is
    raised in :class:`SimulationInterrupted` (or returned).
    """
    global _INTERRUPT
    outer = _INTERRUPT
    with _InterruptFlag() as flag:
        _INTERRUPT = flag
        try:
            return _simulate(plant, controller, trajectory, duration, control_rate, start,
                             sensor, force_limit, check_workspace, engine, on_failure,
                             max_tracking_error, external_force)
        finally:
            _INTERRUPT = outer


#: the flag of the run in progress (set by simulate)
_INTERRUPT = None


def _simulate(plant, controller, trajectory, duration, control_rate, start, sensor,
              force_limit, check_workspace, engine, on_failure, max_tracking_error,
              external_force):
    from ._jit import compile_seconds

    c0 = compile_seconds()
    for what, obj, needs, hint in (
            ("plant", plant, ("physics_dt", "reset", "measure", "robot"),
             "a lindelta plant (RigidRodPlant, plants.make_plant)"),
            ("controller", controller, ("reset", "__call__"),
             "a lindelta Controller or a callable f = controller(t, q, qd, ref) with reset()"),
            ("trajectory", trajectory, ("evaluate",), "a lindelta Trajectory (Helix, Hold, ...)")):
        if not all(hasattr(obj, a) for a in needs):
            raise ParameterError(f"{what} must be {hint}, got {type(obj).__name__}", keys=what)
    if sensor is not None and not isinstance(sensor, SensorModel):
        raise ParameterError(f"sensor must be a SensorModel or None, got {type(sensor).__name__}",
                             keys="sensor")
    try:
        duration = float(duration)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"duration must be a number (s), got {duration!r}",
                             keys="duration") from None
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be > 0 s, got {duration!r}", keys="duration")
    if engine not in ("auto", "python", "compiled"):
        raise ParameterError(f"engine must be 'auto', 'python' or 'compiled', got {engine!r}",
                             keys="engine")
    if on_failure not in ("raise", "return"):
        raise ParameterError(f"on_failure must be 'raise' or 'return', got {on_failure!r}")
    try:
        max_err = float(max_tracking_error)
    except (TypeError, ValueError, OverflowError):
        max_err = float("nan")
    if not max_err > 0:
        raise ParameterError(f"max_tracking_error must be > 0 m (inf: no bound), got "
                             f"{max_tracking_error!r}", keys="max_tracking_error")
    n_sub = substeps(control_rate, plant.physics_dt)
    period = 1.0 / float(control_rate)
    too_long = run_length_problem(duration, float(control_rate))
    if too_long:
        raise ParameterError(too_long, keys="duration")
    n_ticks = int(round(duration / period))
    if n_ticks < 1 or abs(n_ticks * period - duration) > 1e-9 * max(1.0, duration):
        raise ParameterError(f"duration {duration} s is not a whole number of control periods "
                             f"({period:.9g} s)", keys="duration")
    if n_ticks * n_sub > MAX_PHYSICS_STEPS:
        raise ParameterError(
            f"a run of {duration:g} s at {float(control_rate):g} Hz with physics step "
            f"{plant.physics_dt:.3g} s is {n_ticks:,} control periods x {n_sub:,} steps = "
            f"{n_ticks * n_sub:.3g} physics steps; at most {MAX_PHYSICS_STEPS:.0e} are allowed: "
            f"shorten the run or use a larger physics_dt", keys="duration")
    sensor = sensor or SensorModel()
    fmax_act = as_force_limit(force_limit)
    # the engine's own actuator limit (MuJoCo's ctrlrange) applied by the loop too, so
    # that every logged force, the last sample's included, is the force applied
    fmax_act = np.minimum(fmax_act, getattr(plant, "actuator_limit", np.inf))

    n = n_ticks + 1
    t = np.arange(n) * period
    fext, fext_meta = _external_force(external_force, t)
    robot = plant.robot
    # the trajectory made for this robot (the pick-and-place cycle's default
    # size scales to the workspace, with a UserWarning), as the config loader does
    fit = getattr(trajectory, "for_robot", None)
    if callable(fit):
        trajectory = fit(robot)
    p_ref, pd_ref, pdd_ref = (np.ascontiguousarray(a, dtype=float)
                              for a in trajectory.evaluate(t))
    if check_workspace:
        check_points(robot, t, p_ref)
    q_ref, qd_ref, qdd_ref = joint_reference_points(robot, t, p_ref, pd_ref, pdd_ref)
    q_ref, qd_ref, qdd_ref = (np.ascontiguousarray(a) for a in (q_ref, qd_ref, qdd_ref))
    q0, qd0 = start_state(robot, start, q_ref[0], qd_ref[0])
    noise, drop = sensor.streams(n)

    res = SimResult(t=t, q=np.full((n, 3), np.nan), qd=np.full((n, 3), np.nan),
                    q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref,
                    p=np.full((n, 3), np.nan), p_ref=p_ref, f=np.full((n, 3), np.nan))
    res.meta = {"plant": plant.settings(), "controller": repr(controller),
                "control_rate_hz": float(control_rate), "physics_dt_s": plant.physics_dt,
                "substeps": n_sub, "duration_s": n_ticks * period,
                "start": start if isinstance(start, str) else list(map(float, start)),
                "sensor": sensor.config(),
                "force_limit_n": None if force_limit is None else fmax_act.tolist(),
                "max_tracking_error_m": max_err, "external_force_n": fext_meta,
                "trajectory": trajectory.config() if callable(getattr(trajectory, "config", None))
                else repr(trajectory)}

    compiled_law = isinstance(controller, Controller) and controller.compiled
    if engine == "compiled" and not (compiled_law and plant.compiled):
        raise ParameterError("engine='compiled' needs a controller with a compiled law (a "
                             "lindelta.controllers.Controller) and a plant with compiled read "
                             "and step", keys="engine")
    use_compiled = compiled_law and plant.compiled and engine != "python" and JIT_ENABLED
    res.meta["engine"] = "compiled" if use_compiled else "python"

    controller.reset()
    plant.reset(q0, qd0)
    if isinstance(controller, Controller):
        law, cparams, cstate = type(controller).law, controller.params, controller.state
    else:
        law, cparams, cstate = _python_law(controller), np.zeros(1), np.zeros(1)
    if use_compiled:
        loop = ready(run_ticks)
        law, read_fn, step_fn = (pointer(fn) for fn in (law, type(plant).read,
                                                        type(plant).step_fn))
    else:
        loop = getattr(run_ticks, "py_func", run_ticks)
        read_fn, step_fn = ready(type(plant).read), ready(type(plant).step_fn)

    # the platform at t = 0, for the tracking bound
    q_0, qd_0, p_0 = plant.measure()
    e0 = float(np.linalg.norm(p_ref[0] - p_0)) if np.isfinite(p_0).all() else 0.0
    zr = robot.z_max - robot.z_min
    # the rail strokes, (3,) each: one value for every rail or one per rail
    q_lo = np.broadcast_to(np.asarray(-np.inf if getattr(robot, "q_min", None) is None
                                      else robot.q_min, dtype=float), (3,))
    q_hi = np.broadcast_to(np.asarray(np.inf if getattr(robot, "q_max", None) is None
                                      else robot.q_max, dtype=float), (3,))
    bounds = np.array([max_err + e0, robot.z_min - WORKSPACE_MARGIN * zr,
                       robot.z_max + WORKSPACE_MARGIN * zr, *q_lo, *q_hi])
    diag_names = tuple(plant.diagnostics)
    diag_log = np.full((n, max(1, len(diag_names))), np.nan)
    info = np.zeros(6)
    sprev = np.zeros(6)
    # a chunk of bounded work: a look for Ctrl-C at least every
    # CHUNK_PHYSICS_STEPS physics steps (or every tick, if one has more)
    chunk = max(1, min(int(plant.chunk_ticks), CHUNK_PHYSICS_STEPS // n_sub))
    k, st, message = 0, S.OK, ""
    intr = _INTERRUPT
    if intr.hit:  # Ctrl-C while the run was being prepared
        st = S.INTERRUPTED
    t_start, told = time.perf_counter(), False
    while k < n and st == S.OK:
        k1 = min(n, k + chunk)
        k_next, st = loop(law, cparams, cstate, read_fn, step_fn,
                          plant.pf, plant.pi, t, q_ref, qd_ref, qdd_ref, p_ref, fext,
                          noise, drop, float(sensor.quantization), int(sensor.delay), sprev,
                          res.q, res.qd, res.p, res.f, diag_log, fmax_act, bounds, info,
                          k, k1, n_sub)
        failed = plant.check_chunk(float(t[k]), float(t[k1 - 1]))
        if failed:
            message = (f"{S.message(S.ENGINE_UNSTABLE, t[k1 - 1], t0=f'{t[k]:.6g}')}"
                       f" ({failed})")
            st, k_next = S.ENGINE_UNSTABLE, k
            break
        k = k_next
        if st == S.OK and intr.hit and k < n:
            st = S.INTERRUPTED
        if not told and st == S.OK and k < n:
            told = True
            spent = time.perf_counter() - t_start
            left = spent * (n - k) / max(k, 1)
            if left > SLOW_RUN_S:
                warnings.warn(
                    f"this run is {n_ticks:,} control periods x {n_sub:,} physics steps = "
                    f"{n_ticks * n_sub:.3g} steps: about {left + spent:.0f} s at the speed of "
                    f"its first {k} periods (Ctrl-C stops it, keeping the samples so far)",
                    stacklevel=3)
    # numba's compile time inside this call (0 once the cache is warm): part
    # of the run's wall time that is not the run's work
    res.meta["compile_s"] = compile_seconds() - c0
    for i, name in enumerate(diag_names):
        res.extra[name] = diag_log[:, i]
    res.meta["plant_summary"] = plant.summary({nm: diag_log[:k, i]
                                               for i, nm in enumerate(diag_names)})
    res.meta["status"] = S.name(st)
    if st == S.OK:
        return res
    if not message:
        tk = t[min(k, n - 1)]
        raised = getattr(law, "raised", None)
        if st == S.LAW_FAILED and info[0] == PY_BAD_SHAPE and raised is not None:
            why = " ".join(str(raised).split())
            message = (f"the controller raised {type(raised).__name__}"
                       f"{': ' + why if why else ''} at t = {t[max(k - 1, 0)]:.6g} s; run stopped")
        elif st == S.LAW_FAILED and info[0] == PY_BAD_SHAPE:
            bad = getattr(law, "bad", None)
            message = S.message(S.BAD_SHAPE, tk, got=(f"an array of shape {bad}" if bad
                                                      else "something that is not numbers"))
        elif st == S.NAN_FORCE:
            message = S.message(st, t[max(k - 1, 0)], f=str(res.f[max(k - 1, 0)].tolist()))
        elif st == S.LAW_FAILED:
            message = S.message(st, t[max(k - 1, 0)], info)
        else:
            message = S.message(st, tk, info)
    out = res.head(k)
    out.complete = False
    out.message = message
    out.meta["status"] = S.name(st)
    if st == S.INTERRUPTED:
        if on_failure == "raise":
            raise SimulationInterrupted(message, result=out)
        return out
    if on_failure == "raise":  # a Python controller's own error is kept as the cause
        raise SimulationError(message, result=out) from getattr(law, "raised", None)
    return out


def warm_up(plant=("rigid-rod",), controller=None, trajectory=None, **simulate_kwargs) -> float:
    """Compile (or load from numba's on-disk cache) the code of a run.

    ``warm_up(plant, controller, trajectory, **simulate_kwargs)`` runs a few
    control periods of these very objects (the plant and the controller are
    reset by every run, so they serve the real run afterwards unchanged):
    the loop, the controller's law and the plant's read and step, whatever
    they are. ``warm_up(("rigid-rod", "mujoco"))`` (plant names, no
    controller) warms every registered controller that has an ``example``
    on each plant named, along the paper's helix.

    Call it in a parent process before starting worker processes: the workers
    then load the cached code (or, forked, inherit it) instead of each
    compiling it, and never write the cache at the same time.

    Returns the seconds numba spent compiling (0 with a warm cache).
    """
    from ._jit import compile_seconds

    c0 = compile_seconds()
    if controller is None:
        from .controllers import CONTROLLERS
        from .params import RobotParams
        from .plants import make_plant
        from .trajectories import Helix

        names = (plant,) if isinstance(plant, str) else tuple(plant)
        robot = RobotParams.paper()
        for name in names:
            p = make_plant(name, robot)
            for cls in CONTROLLERS.values():
                ex = getattr(cls, "example", None)
                try:
                    ctrl = None if ex is None else ex(robot)
                except LindeltaError:  # an example that needs another robot: not warmed
                    continue
                if ctrl is not None:
                    _warm_run(p, ctrl, Helix.paper(), {})
    else:
        _warm_run(plant, controller, trajectory, simulate_kwargs)
    return compile_seconds() - c0


#: control periods of a warm-up run: the loop runs its first chunk, which
#: needs every compiled function of the run
WARM_UP_TICKS = 2


def _warm_run(plant, controller, trajectory, kwargs) -> None:
    """A run of :data:`WARM_UP_TICKS` control periods, whatever its outcome."""
    kw = dict(kwargs)
    rate = float(kw.pop("control_rate", 1000.0))
    kw.pop("duration", None)
    kw.pop("on_failure", None)
    try:
        simulate(plant, controller, trajectory, WARM_UP_TICKS / rate, control_rate=rate,
                 on_failure="return", **kw)
    except LindeltaError:
        pass  # a run that cannot start: the real run says why
