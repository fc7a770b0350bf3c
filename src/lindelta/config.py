"""Experiment configuration: TOML files validated against an explicit schema.

An experiment file has these tables (every one optional except
``[controller]``; ``docs/configuration.md`` lists every key, its unit, default
and allowed values)::

    [robot]                 any RobotParams field; omitted = Table I
    [trajectory]            type = one of the registered trajectories, and its fields
    [controller]            type = one of the registered controllers, and its fields
    [controller.model_robot]  RobotParams overrides for the controller's own
                            model only (e.g. a payload it does not know)
    [plant]                 type = one of the registered plants; physics_dt, viscous,
                            coulomb and the plant's other options
    [simulation]            the keyword arguments of simulate (simulation_schema)
    [sensor]                SensorModel fields

Each table is a :class:`lindelta.schema.Schema` (a typed one a
:class:`~lindelta.schema.Tagged`: its ``type`` first, then the named class's
schema), declared once: ``ROBOT`` from RobotParams' field metadata,
:func:`simulation_schema` from simulate's signature, the typed tables from
the registries (``SCHEMA.table(name)``). :func:`resolve_table` resolves a
table of any input file (sweep, compare, tune, cycle files use it too).

Values are checked as they are read. Every problem raises
:class:`~lindelta.errors.ConfigError` with a one-line message that names the
file, the table and the key, says what is allowed and, for an unknown key,
suggests the nearest known one. Cross-checks (robot geometry, positive
definite gains, a physics step that divides the control period, a trajectory
that stays in the workspace and away from singularities) also run at load
time, before anything is simulated.

Public API
----------
load_experiment(path) -> Experiment
load_robot(path) -> RobotParams   (only [robot] is needed)
Experiment.from_dict(d, source="<dict>") -> Experiment
Experiment.with_overrides({"controller.kp": 2000, ...}) -> Experiment
build(experiment) -> (plant, controller, trajectory, simulate_kwargs)
run_experiment(experiment) -> SimResult
paper_experiment(controller="ctc" | "pid", plant="mujoco") -> Experiment
"""

from __future__ import annotations

import copy
import functools
import inspect
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import plugins
from ._util import nearest as _nearest, read_toml, show as _show, suggest as _suggest
from .errors import ConfigError, ParameterError, WorkspaceError
from .params import RobotParams

__all__ = ["Experiment", "load_experiment", "load_robot", "build", "run_experiment",
           "paper_experiment", "SCHEMA", "ROBOT", "TOP", "resolve_table", "robot_from_table",
           "simulation_schema"]



from .schema import REQUIRED as _REQUIRED, Field as Key, Schema, Tagged, \
    choice, optional, real, scalar_or_vec3, start_value, table_path, text, vec3
from .schema import REGISTRY_VERSION


def _robot_schema() -> Schema:
    """The [robot] table: RobotParams' fields with their units, docs and
    defaults (declared once, as dataclass metadata in lindelta.params)."""
    checks = {"number": real, "vec3": vec3, "stroke": scalar_or_vec3}
    keys = {}
    for name, info in RobotParams.field_info().items():
        default = info["default"]
        keys[name] = Key(checks[info["shape"]](),
                         list(default) if isinstance(default, tuple) else default,
                         info["unit"], info["doc"])
    return Schema(**keys).with_options(hint=RobotParams.key_hint,
                                       doc="the robot (omitted: Table I of the paper)")


#: the [robot] table (and [controller.model_robot], its overrides)
ROBOT = _robot_schema()


@functools.lru_cache(maxsize=1)
def simulation_schema() -> Schema:
    """The [simulation] table: the keyword arguments of
    :func:`lindelta.simulate`, with its defaults (stated once, in its signature)."""
    from .simulation import simulate

    sim = {k: p.default for k, p in inspect.signature(simulate).parameters.items()}
    return Schema(
        duration=Key(real(positive=True), 10.0, "s",
                     "length of the run; a whole number of control periods"),
        control_rate=Key(real(positive=True), sim["control_rate"], "Hz",
                         "controller sample rate"),
        start=Key(start_value(), sim["start"], "m",
                  "'paper': at rest at (0, 0, z_min); 'reference': on the reference; "
                  "[x, y, z]: at rest there"),
        force_limit=Key(optional(scalar_or_vec3(positive=True)), sim["force_limit"], "N",
                        "actuator saturation of the applied force"),
        external_force=Key(optional(scalar_or_vec3()), sim["external_force"], "N",
                           "constant force on the rails that the controller does not know "
                           "(a disturbance), beside the actuator force"),
        engine=Key(choice("auto", "python", "compiled"), sim["engine"], "",
                   "simulation loop: compiled when the controller's law is compiled"),
        max_tracking_error=Key(real(positive=True), sim["max_tracking_error"], "m",
                               "the run stops, incomplete, when |p_ref - p| exceeds this plus "
                               "the error at t = 0"),
    ).with_options(doc="the run: its length, rate, start and the actuators' limits")


def _summaries(reg) -> dict:
    def one(c):
        text = getattr(c, "summary_text", None) or getattr(c, "summary", "")
        return text if isinstance(text, str) else ""
    return {n: one(c) for n, c in reg.items()}


def _kinds(reg) -> str:
    return "; ".join(f"{n!r}: {s}" for n, s in _summaries(reg).items())


def _registry_schema() -> dict:
    """Table name -> its Schema (or Tagged: a table with a ``type``), the
    typed ones taken from the registered classes (each declares its own
    fields)."""
    from .controllers import CONTROLLERS
    from .plants import COMMON, PLANTS
    from .sensor import SensorModel
    from .trajectories import TRAJECTORIES

    return {
        "robot": ROBOT,
        "trajectory": Tagged(
            Key(choice(*sorted(TRAJECTORIES)), "helix", "",
                "kind of reference path (" + _kinds(TRAJECTORIES) + ")"),
            {n: c.schema for n, c in TRAJECTORIES.items()},
            doc="the reference the platform follows", summaries=_summaries(TRAJECTORIES)),
        "controller": Tagged(
            Key(choice(*sorted(CONTROLLERS)), _REQUIRED, "",
                "the controller (" + _kinds(CONTROLLERS) + ")"),
            {n: c.schema for n, c in CONTROLLERS.items()},
            tables={"model_robot": ROBOT.with_options(
                partial=True, doc="RobotParams overrides for the controller's own model only "
                                  "(controllers with a model: e.g. a payload it does not know)")},
            doc="the control law and its gains (required)", summaries=_summaries(CONTROLLERS)),
        "plant": Tagged(
            Key(choice(*sorted(PLANTS)), "mujoco", "", "the simulated robot"),
            {n: Schema(**{k: f for k, f in c.schema.items() if k not in COMMON})
             for n, c in PLANTS.items()},
            common=COMMON, doc="the simulated robot and its physics",
            summaries=_summaries(PLANTS)),
        "simulation": simulation_schema(),
        "sensor": SensorModel.schema.with_options(doc="the position encoders"),
    }


def _compat(sch) -> dict:
    """A table's schema as ``{"common": fields, "by_type": {type: fields}}``."""
    if isinstance(sch, Tagged):
        return {"common": {sch.tag: sch.tag_field, **sch.common.fields},
                "by_type": {n: {k: f for k, f in s.fields.items() if k not in sch.common}
                            for n, s in sch.options.items()},
                **({"subtables": {k: "robot" for k in sch.common.tables}}
                   if sch.common.tables else {})}
    return {"common": dict(sch.fields)}


class _Schema(dict):
    """``SCHEMA``: table -> ``{"common": fields, "by_type": {type: fields}}``,
    a view of the tables' schemas (:meth:`table` gives the Schema itself),
    rebuilt when a registry has changed
    since the last access (a plug-in registered later is seen). Building it
    takes about 1 ms and a config is read with ~15 lookups, so it is kept
    while the registries stay the same (treat it as read-only)."""

    _version = None
    _value = None
    _tables = None

    def _get(self):
        if self._version != REGISTRY_VERSION[0] or self._value is None:
            tables = _registry_schema()  # imports the plug-ins it names: read the count after
            self._tables = tables
            self._value = {t: _compat(s) for t, s in tables.items()}
            self._version = REGISTRY_VERSION[0]
        return self._value

    def table(self, name: str):
        """The Schema (or Tagged) that resolves table ``name`` ([robot] without
        building the others: a command that reads only the robot imports no
        plug-in)."""
        if name == "robot":
            return ROBOT
        self._get()
        return self._tables[name]

    def __getitem__(self, k):
        return self._get()[k]

    def __iter__(self):
        return iter(self._get())

    def __contains__(self, k):
        return k in self._get()

    def __len__(self):
        return len(self._get())

    def keys(self):
        return self._get().keys()

    def items(self):
        return self._get().items()

    def values(self):
        return self._get().values()

    def get(self, k, default=None):
        return self._get().get(k, default)


SCHEMA = _Schema()
_TABLES = ("robot", "trajectory", "controller", "plant", "simulation", "sensor")


#: the top level of an experiment (or robot) file, beside its tables
TOP = Schema(description=Key(text(), "", "", "free text describing the experiment")
             ).with_options(doc="an experiment file's own keys")
_TOP_KEYS = TOP.fields
#: tables of a robot file that ``lindelta workspace`` and ``lindelta cycle``
#: read and check (the actuators' limits, the test cycle, the drive); an
#: experiment accepts them and does not use them, so that one robot file
#: serves every command
PLANNING_TABLES = ("actuators", "cycle", "transmission")


# --------------------------------------------------------------------------- #
class _Ctx:
    """Where a value comes from, for messages: the source and the table."""

    def __init__(self, source: str):
        self.source = source

    def error(self, table: str | None, key: str | None, msg: str) -> ConfigError:
        # a key with a newline or other control character is shown quoted, so
        # that the message stays one line
        if isinstance(key, str) and not key.isprintable():
            key = repr(key)
        if isinstance(table, str) and not table.isprintable():
            table = repr(table)
        msg = msg.replace("\n", "\\n").replace("\r", "\\r")
        where = ""
        if table:
            where += f"[{table}]"
        if key:
            where += (" " if where else "") + key
        return ConfigError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}",
                           source=self.source, table=table, key=key, reason=msg)


def resolve_table(schema, raw, source, table: str | None, key_prefix: str = "",
                  **kw) -> dict:
    """``raw`` (a table of file ``source``; None: omitted) resolved by
    ``schema`` (a Schema or Tagged): the one way every input file's tables are
    read. A problem raises ConfigError ``"<source>: [table] key: reason"``
    with source, table (a nested table's dotted name) and key as data;
    ``key_prefix`` is put before the key (a leaf table of dotted keys)."""
    ctx = source if isinstance(source, _Ctx) else _Ctx(str(source))
    try:
        return schema.resolve(raw, owner=table or "", **kw)
    except ParameterError as exc:
        where = ".".join(([table] if table else []) + list(table_path(exc))) or None
        if not exc.keys:  # the table itself is not a table
            if key_prefix:
                raise ctx.error(where, key_prefix.rstrip("."), exc.reason) from None
            raise ctx.error(None, None, f"[{where}] {exc.reason}" if where else exc.reason) \
                from None
        raise ctx.error(where, key_prefix + exc.keys[0], exc.reason) from None


def _resolve(ctx: _Ctx, name: str, raw) -> dict:
    """Table ``name`` of an experiment (None: omitted) resolved by its schema."""
    return resolve_table(SCHEMA.table(name), raw, ctx, name)


def _robot_from(ctx: _Ctx, table: str, values: dict) -> RobotParams:
    try:
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return RobotParams(**kw)
    except ParameterError as exc:
        raise ctx.error(table, ", ".join(exc.keys) or None,
                        f"robot parameters cannot be built: {exc}") from None


def _check_top(ctx: _Ctx, d) -> dict:
    """Check the top level of a configuration: a table whose keys are known
    tables or top-level keys; returns the checked top-level keys."""
    if not isinstance(d, dict):
        raise ctx.error(None, None, f"a configuration must be a table of tables, got "
                                    f"{type(d).__name__}")
    allowed_top = list(_TABLES) + list(PLANNING_TABLES) + list(_TOP_KEYS)
    for k, v in d.items():
        if k in _TOP_KEYS or (k in PLANNING_TABLES and isinstance(v, dict)):
            continue
        if k not in _TABLES:
            near = _nearest(k, allowed_top)
            what = f"table [{k}]" if isinstance(v, dict) else f"top-level key {k!r}"
            hint = f"; did you mean [{near}]?" if near in _TABLES else \
                f"; did you mean {near!r}?" if near else ""
            raise ctx.error(None, None, f"unknown {what}{hint or ';'} allowed: "
                            + ", ".join(f"[{t}]" for t in _TABLES + PLANNING_TABLES)
                            + ", description")
    return resolve_table(TOP, {k: v for k, v in d.items() if k in TOP}, ctx, None,
                         partial=True)


def _robot_table(ctx: _Ctx, raw) -> RobotParams:
    """The [robot] table (None: omitted) as validated RobotParams."""
    return _robot_from(ctx, "robot", _resolve(ctx, "robot", raw))


def robot_from_table(raw, source: str) -> RobotParams:
    """A ``[robot]`` table (None: omitted) of file ``source`` as validated
    RobotParams; ConfigError naming the file and the key otherwise."""
    return _robot_table(_Ctx(str(source)), raw)


# --------------------------------------------------------------------------- #
#: A trajectory sample with a coordinate beyond this many times the robot's
#: size (a + L + z_max) is far outside any workspace: refused as such before
#: the workspace check, whose messages round the point (and would overflow).
_FAR_FACTOR = 10.0


@functools.lru_cache(maxsize=256)
def _cached_trajectory_check(geometry: tuple, traj, duration: float, dt: float):
    """check_trajectory depends only on the geometry: cache it (a sweep over
    gains or payloads checks the same path once)."""
    from .trajectories import check_points

    robot = RobotParams(**dict(geometry))
    # the grid of check_trajectory(robot, traj, duration, dt)
    n = int(round(duration / dt))
    t = np.linspace(0.0, n * dt, n + 1)
    with np.errstate(all="ignore"):
        p, _, _ = traj.evaluate(t)
        far = _FAR_FACTOR * (robot.a + robot.L + abs(robot.z_max))
        bad = ~np.all(np.isfinite(p) & (np.abs(p) <= far), axis=1)
    k = int(np.argmax(bad)) if bad.any() else n + 1
    try:
        # an ordinary workspace failure before the first absurd sample comes first
        check_points(robot, t[:k], p[:k])
        if k > n:  # the whole path is in the workspace: its speed must be sane too
            from .trajectories import joint_reference_points
            _, pd, pdd = traj.evaluate(t)
            joint_reference_points(robot, t, p, pd, pdd)
    except WorkspaceError as exc:
        return str(exc)
    if k <= n:
        shown = "[" + ", ".join(f"{x:.6g}" for x in p[k]) + "]"
        what = "not finite" if not np.all(np.isfinite(p[k])) else \
            f"far outside the workspace (a coordinate beyond {far:.3g} m: millimetres? " \
            f"lindelta uses SI units, m)"
        return f"trajectory fails at t = {t[k]:.6g} s, p = {shown} m: {what}"
    return None


def _geometry_key(robot: RobotParams) -> tuple:
    names = ("a", "c", "d", "L", "tower_angles_deg", "z_min", "z_max", "rod_radius",
             "parallelogram_width", "q_min", "q_max", "joint_incline_min_deg",
             "joint_incline_max_deg", "joint_skew_max_deg", "rail_radius")
    return tuple((n, getattr(robot, n)) for n in names)


@dataclass(frozen=True)
class Experiment:
    """One validated experiment.

    Attributes
    ----------
    source : str
        Where it came from (a file path, ``"<dict>"``, ...), used in messages.
    robot : RobotParams
        The simulated robot.
    model_robot : RobotParams or None
        The robot the computed-torque controller's model believes in (``robot``
        with the ``[controller.model_robot]`` overrides); None for PID.
    trajectory : Helix or Hold
    sensor : SensorModel
    resolved : dict (property, a copy)
        The whole configuration with every default filled in, JSON-ready; it
        loads again to the same experiment.
    config : dict (property, a copy)
        The configuration exactly as given (what :meth:`with_overrides` edits).
    warnings : tuple of str
        What the loader warns about, one line each (a ``pick_place`` cycle
        of default size scaled down to fit the workspace); empty if nothing.
    """

    source: str
    robot: RobotParams
    model_robot: RobotParams | None
    trajectory: Any
    sensor: Any
    _resolved: dict = field(repr=False)
    _config: dict = field(repr=False, compare=False)
    #: what the loader warns about (one line each, e.g. a pick-and-place
    #: cycle scaled to fit); the CLI prints them and results.json records them
    warnings: tuple = field(default=(), compare=False)

    @property
    def resolved(self) -> dict:
        return copy.deepcopy(self._resolved)

    @property
    def config(self) -> dict:
        return copy.deepcopy(self._config)

    @property
    def plant_type(self) -> str:
        return self._resolved["plant"]["type"]

    @property
    def controller_type(self) -> str:
        return self._resolved["controller"]["type"]

    # ------------------------------------------------------------------ #
    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "Experiment":
        """Validate a configuration given as nested dicts (the parsed TOML).

        ``None`` stands for an omitted optional value (``force_limit``).
        Raises ConfigError naming ``source``, the table and the key.
        """
        from .kinematics import check_point
        from .sensor import SensorModel
        from .simulation import run_length_problem, substeps
        from .trajectories import TRAJECTORIES

        ctx = _Ctx(str(source))
        res = _check_top(ctx, d)
        if "controller" not in d:
            from .controllers import CONTROLLERS

            raise ctx.error("controller", None,
                            "missing required table; it needs type = one of "
                            + ", ".join(repr(n) for n in CONTROLLERS)
                            + " with that controller's keys (e.g. type = 'ctc' with kp, kv)")

        # [robot]
        robot = _robot_table(ctx, d.get("robot"))
        res["robot"] = robot.to_dict()

        # [trajectory]
        tr = _resolve(ctx, "trajectory", d.get("trajectory"))
        try:
            # resolved by its schema above: built from the values as they are
            traj = TRAJECTORIES[tr["type"]].from_resolved(tr)
            # made for this robot (the pick-and-place cycle's default size is
            # scaled to its workspace); what it warns is kept with the run
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                fitted = traj.for_robot(robot)
        except ParameterError as exc:
            raise ctx.error("trajectory", ", ".join(exc.keys) or None, exc.reason) from None
        notes = tuple(f"[trajectory]: {w.message}" for w in caught
                      if issubclass(w.category, UserWarning))
        if fitted is not traj:  # record what runs, so that the resolved config reruns it
            traj = fitted
            tr = {"type": tr["type"], **{k: v for k, v in fitted.config().items()
                                         if k != "type"}}
        res["trajectory"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                             for k, v in tr.items()}

        # [controller] and [controller.model_robot]
        from .controllers import CONTROLLERS
        ctl = _resolve(ctx, "controller", d.get("controller"))
        ccls = CONTROLLERS[ctl["type"]]
        given = set(d.get("controller") or {})
        over = ctl.pop("model_robot", None) or {}
        if hasattr(ccls, "check_config"):
            try:
                ctl = ccls.check_config(ctl, given)
            except ParameterError as exc:
                raise ctx.error("controller", ", ".join(exc.keys) or None, exc.reason) from None
        model_robot = None
        if ccls.has_model:
            model_robot = _robot_from(ctx, "controller.model_robot", {**res["robot"], **over})
            ctl["model_robot"] = over
        elif "model_robot" in given:
            raise ctx.error("controller", "model_robot",
                            f"applies only to controllers with a model of their own; "
                            f"type = {ctl['type']!r} has none")
        try:  # cross-field checks of the controller (a build costs microseconds)
            ccls.from_config({k: v for k, v in ctl.items() if k not in ("type", "model_robot")},
                             robot, model_robot or robot)
        except ParameterError as exc:
            raise ctx.error("controller", ", ".join(exc.keys) or None, exc.reason) from None
        res["controller"] = ctl

        # [plant]
        from .plants import PLANTS
        pl = _resolve(ctx, "plant", d.get("plant"))
        pcls = PLANTS[pl["type"]]
        dt_max = pcls.max_physics_dt
        if pl["physics_dt"] > dt_max:
            raise ctx.error("plant", "physics_dt", f"must be in (0, {dt_max:g}] s for type = "
                                                   f"{pl['type']!r}, got {pl['physics_dt']:g}")
        if hasattr(pcls, "validate"):
            try:
                pcls.validate(robot, {k: v for k, v in pl.items() if k != "type"})
            except ParameterError as exc:
                table = "robot" if exc.keys and exc.keys[0] in RobotParams.field_names() \
                    and exc.keys[0] not in pl else "plant"
                raise ctx.error(table, ", ".join(exc.keys) or None,
                                f"plant {pl['type']!r}: {exc.reason}") from None
        res["plant"] = pl

        # [simulation]
        sim = _resolve(ctx, "simulation", d.get("simulation"))
        try:
            substeps(sim["control_rate"], pl["physics_dt"])
        except ParameterError as exc:
            raise ctx.error("simulation", "control_rate",
                            f"{exc} (control_rate = {sim['control_rate']:g} Hz, "
                            f"[plant] physics_dt = {pl['physics_dt']:g} s)") from None
        period = 1.0 / sim["control_rate"]
        too_long = run_length_problem(sim["duration"], sim["control_rate"])
        if too_long:
            raise ctx.error("simulation", "duration", too_long)
        n_ticks = int(round(sim["duration"] / period))
        if n_ticks < 1 or abs(n_ticks * period - sim["duration"]) > 1e-9 * max(1.0, sim["duration"]):
            raise ctx.error("simulation", "duration",
                            f"must be a whole number of control periods ({period:.9g} s at "
                            f"{sim['control_rate']:g} Hz), got {sim['duration']:g}")
        if isinstance(sim["start"], list):
            chk = check_point(robot, np.array(sim["start"]))
            if not chk.ok:
                raise ctx.error("simulation", "start",
                                f"start point {sim['start']} m is not usable: {chk.reason}")
        res["simulation"] = sim

        # [sensor]
        sen = _resolve(ctx, "sensor", d.get("sensor"))
        try:
            sensor = SensorModel.from_resolved(sen)
        except ParameterError as exc:
            raise ctx.error("sensor", ", ".join(exc.keys) or None, exc.reason) from None
        if sen["delay"] > n_ticks:
            raise ctx.error("sensor", "delay", f"must be at most the run's {n_ticks} control "
                                               f"periods, got {sen['delay']}")
        res["sensor"] = sen

        # the trajectory must stay in the workspace for the whole run: checked
        # now, on the control grid, before anything is simulated
        msg = _cached_trajectory_check(_geometry_key(robot), traj, n_ticks * period, period)
        if msg:
            shown = ", ".join(f"{k} = {_show(v)}" for k, v in tr.items() if k != "type")
            raise ctx.error("trajectory", None, f"{msg} (type = {tr['type']!r} with {shown}; "
                                                f"checked over [0, {n_ticks * period:g}] s "
                                                f"before simulating)")
        return cls(source=str(source), robot=robot, model_robot=model_robot, trajectory=traj,
                   sensor=sensor, _resolved=res, _config=copy.deepcopy(d), warnings=notes)

    # ------------------------------------------------------------------ #
    def with_overrides(self, overrides: dict, source: str | None = None) -> "Experiment":
        """A new experiment with dotted keys replaced, validated like a file.

        Parameters
        ----------
        overrides : dict
            ``{"controller.kp": 2000, "robot.m_load": 0.3,
            "controller.model_robot.m_load": 0.0, ...}``. Overrides apply to the
            configuration as given (:attr:`config`), so ``robot.m_load`` also
            changes what a CTC model believes unless ``controller.model_robot``
            overrides it.
        source : str, optional
            Name for messages; default ``"<source> with overrides k=v, ..."``.
        """
        ctx = _Ctx(self.source)
        if not isinstance(overrides, dict):
            raise ctx.error(None, None, f"overrides must be a dict of dotted keys, got "
                                        f"{type(overrides).__name__}")
        cfg = copy.deepcopy(self._config)
        for dotted, value in overrides.items():
            if not isinstance(dotted, str) or not dotted or "." not in dotted:
                raise ctx.error(None, None, f"override key {dotted!r} must be dotted, "
                                            f"'table.key' (e.g. 'controller.kp')")
            parts = dotted.split(".")
            node = cfg
            for depth, part in enumerate(parts[:-1]):
                if depth == 0 and part not in SCHEMA:
                    raise ctx.error(None, None, f"override {dotted!r}: unknown table [{part}]"
                                    f"{_suggest(part, _TABLES) or ';'} allowed: "
                                    + ", ".join(_TABLES))
                nxt = node.get(part)
                if nxt is None:
                    nxt = node[part] = {}
                if not isinstance(nxt, dict):
                    raise ctx.error(None, None, f"override {dotted!r}: "
                                                f"{'.'.join(parts[:depth + 1])} is not a table")
                node = nxt
            node[parts[-1]] = copy.deepcopy(value)
        if source is None:
            shown = ", ".join(f"{k}={_show(v)}" for k, v in overrides.items())
            source = f"{self.source} with overrides {shown}"
        return Experiment.from_dict(cfg, source=source)


# --------------------------------------------------------------------------- #
def load_experiment(path) -> Experiment:
    """Read and validate an experiment TOML file.

    Raises ConfigError (file missing or unreadable, not TOML with line and
    column, or any bad value, naming the file and key).
    """
    p = Path(path)
    doc = read_toml(p, "config")
    plugins.load_document(doc, p)  # its plug-ins, before the tables that name them
    return Experiment.from_dict(doc, source=str(p))


def load_robot(path) -> RobotParams:
    """The robot of a TOML file: its ``[robot]`` table (omitted: Table I).

    A robot-only file (just ``[robot]``, perhaps a ``description``) is
    enough; ``[controller]`` is not required. The top level is checked as
    :func:`load_experiment` checks it (unknown tables are refused). Only the
    ``[robot]`` table is read, also from a whole experiment file: a command
    that needs only the robot (``workspace``, ``calibrate``, ``identify``)
    does not refuse a trajectory or a controller it never uses
    (:func:`load_experiment` validates those).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    RobotParams

    Raises
    ------
    ConfigError
        File missing or unreadable, not TOML, an unknown table, or a bad
        ``[robot]`` value, naming the file and key.
    """
    p = Path(path)
    data = read_toml(p, "config")
    plugins.load_document(data, p)
    ctx = _Ctx(str(p))
    _check_top(ctx, data)
    return _robot_table(ctx, data.get("robot"))


def paper_experiment(controller: str = "ctc", plant: str = "mujoco") -> Experiment:
    """The paper's runs (Tables I-II, the paper's start, the paper's gains).

    Parameters
    ----------
    controller : "ctc" (Kp = 1500, Kv = 200, mass-split model w = 0.5) or
        "pid" (Kp = 2500, Ki = 200, Kd = 350)
    plant : "mujoco" or "rigid-rod"
    """
    if controller == "ctc":
        ctl = {"type": "ctc", "model": "mass-split", "w": 0.5, "kp": 1500.0, "kv": 200.0}
    elif controller == "pid":
        ctl = {"type": "pid", "kp": 2500.0, "ki": 200.0, "kd": 350.0}
    else:
        raise ConfigError(f"paper_experiment: controller must be 'ctc' or 'pid', got "
                          f"{controller!r}")
    d = {"description": f"the paper's {controller.upper()} run (Tables I-II, the paper's start)",
         "robot": {}, "trajectory": {"type": "helix"}, "controller": ctl,
         "plant": {"type": plant},
         "simulation": {"duration": 10.0, "control_rate": 1000.0, "start": "paper"}}
    return Experiment.from_dict(d, source=f"paper_experiment({controller!r}, plant={plant!r})")


# --------------------------------------------------------------------------- #
def _make_plant(ctx: _Ctx, plant_table: dict, robot: RobotParams):
    from .plants import make_plant

    pl = dict(plant_table)
    ptype = pl.pop("type")
    try:
        return make_plant(ptype, robot, resolved=True, **pl)
    except ParameterError as exc:
        raise ctx.error("plant", ", ".join(exc.keys) or None,
                        f"plant {ptype!r} cannot be built: {exc.reason}") from None


def build(experiment: Experiment):
    """Objects of an experiment: (plant, controller, trajectory, simulate_kwargs).

    ``simulate(plant, controller, trajectory, **simulate_kwargs)`` runs it.
    The trajectory was already checked when the experiment was loaded, so
    ``simulate_kwargs`` has ``check_workspace=False``.
    """
    from .controllers import CONTROLLERS

    r = experiment._resolved
    ctx = _Ctx(experiment.source)
    plant = _make_plant(ctx, r["plant"], experiment.robot)
    c = dict(r["controller"])
    cls = CONTROLLERS[c.pop("type")]
    c.pop("model_robot", None)
    try:
        controller = cls.from_config(c, experiment.robot, experiment.model_robot or experiment.robot)
    except ParameterError as exc:
        raise ctx.error("controller", ", ".join(exc.keys) or None, exc.reason) from None
    s = r["simulation"]
    kwargs = {"duration": s["duration"], "control_rate": s["control_rate"],
              "start": s["start"] if isinstance(s["start"], str) else np.array(s["start"]),
              "sensor": experiment.sensor, "force_limit": s["force_limit"],
              "engine": s["engine"], "check_workspace": False,
              "max_tracking_error": s["max_tracking_error"],
              "external_force": s["external_force"]}
    return plant, controller, experiment.trajectory, kwargs


def run_experiment(experiment: Experiment, on_failure: str = "raise"):
    """Build and simulate; returns the SimResult.

    A run that stops early raises SimulationError carrying the partial result
    (``on_failure="raise"``) or returns it marked incomplete (``"return"``).
    """
    from .errors import SimulationError
    from .simulation import simulate

    plant, controller, trajectory, kwargs = build(experiment)
    try:
        result = simulate(plant, controller, trajectory, on_failure=on_failure, **kwargs)
    except SimulationError as exc:  # the partial result knows its experiment too
        if exc.result is not None:
            exc.result.experiment = experiment
        raise
    result.experiment = experiment  # SimResult.save records its resolved configuration
    return result
