"""The comparison file: a base experiment, the controllers, the scenarios.

::

    description = "..."

    [compare]                 # all optional
    window = 1.0              # s, left out of the error metrics (settling)
    settle_tol = 0.001        # m, band of the settling time
    metrics = ["rmse", ...]   # the tables and figures to write (default: all)
    trace_every = 10          # keep every n-th sample of the error traces

    [base]                    # an experiment without [controller]: robot,
    [base.plant]              # trajectory, plant, simulation, sensor
    type = "rigid-rod"

    [controllers.ctc]         # name -> a [controller] table
    type = "ctc"
    kp = 1500.0
    kv = 200.0

    [scenarios.helix]         # name -> what changes from the base
    description = "the paper's helix"

    [scenarios.payload]
    payload = 0.5             # kg on the platform that no model knows
    [scenarios.noise]
    sensor = { position_noise = 1e-5, quantization = 1e-6 }
    [scenarios.friction]
    plant = { viscous = 5.0, coulomb = 1.0 }
    [scenarios.saturation]
    force_limit = 20.0        # N, the actuators' limit
    [scenarios.disturbance]
    disturbance_force = [5.0, 0.0, 0.0]   # N on the rails, constant
    [scenarios.hold]
    trajectory = { type = "hold", point = [0.0, 0.0, 0.4] }

A scenario may also hold ``robot``, ``simulation`` and ``plant`` tables
(merged into the base) and ``trajectory`` (replacing the base's). Every
(controller, scenario) pair is validated as an experiment before anything
runs; a pair that cannot run is reported by its names. So is the work: the
settling window must be shorter than every run, and the pairs, the steps of
all runs and the samples of the error traces are bounded (MAX_PAIRS,
MAX_STEPS, MAX_TRACE_SAMPLES), each with the estimate in the message.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from .. import plugins
from .._util import read_toml, show, suggest
from ..errors import ConfigError
from ..schema import REQUIRED, Field, Invalid, Schema, any_table, int_range, real, text, vec3
from .metrics import METRICS

COMPARE = Schema(
    window=Field(real(nonneg=True), 0.0, "s", "settling window left out of the error metrics"),
    settle_tol=Field(real(positive=True), 1e-3, "m", "band |p_ref - p| of the settling time"),
    metrics=Field(lambda v: _metric_list(v), list(METRICS), "", "metrics to rank and draw"),
    trace_every=Field(int_range(1), 10, "samples",
                      "keep every n-th sample of the error traces"),
)

#: Bounds of the work a comparison (or a tuning, :mod:`.tune`) may ask for,
#: checked before anything runs: (controller, scenario) pairs; steps over all
#: runs, a step being a control period or a physics step (the rigid-rod plant
#: does about 5e5 a second on one core: measured 3.2 us per period with one
#: physics step, 141 us with 100, on 2-s runs); and the samples of the error
#: traces kept in ``runs.jsonl`` (about 22 bytes each).
MAX_PAIRS = 10_000
MAX_STEPS = 5e9
MAX_TRACE_SAMPLES = 10_000_000
#: steps a second on one core (rigid-rod plant), for the estimates in messages
STEPS_PER_S = 5e5

#: a scenario: what changes from the base ([scenarios.NAME] of compare,
#: [scenario] of tune); resolved partially (only the keys given)
SCENARIO = Schema(
    description=Field(text(), "", "", "what the scenario is"),
    payload=Field(real(positive=True), None, "kg", "payload on the platform that the "
                                                    "controllers' models do not know"),
    disturbance_force=Field(vec3(), None, "N", "constant force on the three rails, "
                                               "unknown to the controllers (any plant)"),
    force_limit=Field(real(positive=True), None, "N", "actuator force limit"),
    robot=Field(any_table("table of [robot] keys"), None, "", "merged into the base's [robot]"),
    trajectory=Field(any_table("[trajectory] table"), None, "", "replaces the base's "
                                                                "[trajectory]"),
    plant=Field(any_table("table of [plant] keys"), None, "", "merged into the base's [plant]"),
    simulation=Field(any_table("table of [simulation] keys"), None, "",
                     "merged into the base's [simulation]"),
    sensor=Field(any_table("table of [sensor] keys"), None, "", "merged into the base's [sensor]"),
).with_options(partial=True, doc="what changes from the base experiment")
SCENARIO_TABLES = ("robot", "trajectory", "plant", "simulation", "sensor")
SCENARIO_KEYS = {k: f for k, f in SCENARIO.items() if k not in SCENARIO_TABLES}

#: the top level of a comparison file
COMPARE_FILE = Schema(
    description=Field(text(), "", "", "free text describing the comparison"),
    compare=Field(any_table(), {}, "", "the options: the [compare] table"),
    base=Field(any_table("an experiment's tables without [controller]"), {}, "",
               "the base experiment: robot, trajectory, plant, simulation, sensor"),
    controllers=Field(any_table("NAME -> a [controller] table"), REQUIRED, "",
                      "the controllers compared, [controllers.NAME] each a [controller] table"),
    scenarios=Field(any_table("NAME -> a scenario table"), None, "",
                    "the scenarios, [scenarios.NAME] (omitted: the base alone)"),
).with_options(doc="a comparison file (lindelta compare)")


def _metric_list(v):
    if not isinstance(v, list) or not v:
        raise Invalid(f"must be a non-empty list of metric names, got {show(v)}")
    for m in v:
        if m not in METRICS:
            raise Invalid(f"unknown metric {m!r}{suggest(str(m), METRICS) or ';'} known: "
                          f"{', '.join(METRICS)}")
    return list(v)


@dataclass
class Run:
    """One (controller, scenario) pair, validated."""

    controller: str
    scenario: str
    config: dict          # the experiment as a config dict (from_dict loads it)
    f_ext: list | None    # constant rail force, N (disturbance scenarios)
    experiment: object = None   # the validated Experiment (picklable)

    @property
    def id(self) -> str:
        return f"{self.controller}|{self.scenario}"


@dataclass
class CompareSpec:
    source: str
    description: str
    options: dict
    controllers: dict
    scenarios: dict
    runs: list = field(default_factory=list)
    plant_type: str = "rigid-rod"

    @property
    def hash(self) -> str:
        blob = json.dumps({"options": self.options, "runs": [(r.id, r.config, r.f_ext)
                                                              for r in self.runs]},
                          sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()


def run_steps(exp) -> tuple[int, int]:
    """(control periods, steps) of one run of an Experiment: the steps are its
    control periods and its physics steps, the unit of :data:`MAX_STEPS`."""
    from ..simulation import substeps

    sim, pl = exp.resolved["simulation"], exp.resolved["plant"]
    ticks = int(round(sim["duration"] * sim["control_rate"]))
    return ticks, ticks * (1 + substeps(sim["control_rate"], pl["physics_dt"]))


def work_problem(n_runs: int, steps: float, what: str) -> str | None:
    """Why ``n_runs`` runs of ``steps`` steps in all (:func:`run_steps`) are
    too much work, or None; ``what`` says where the runs come from."""
    if steps <= MAX_STEPS:
        return None
    return (f"{what} is up to {n_runs:,} runs and {steps:.3g} steps (control periods and "
            f"physics steps) in all, about {steps / STEPS_PER_S / 3600:.3g} core-hours at "
            f"{STEPS_PER_S:.0e} steps/s (the rigid-rod plant); at most {MAX_STEPS:.0e} steps "
            f"are allowed: fewer or shorter runs, or a larger [plant] physics_dt")


class _Tag:
    """A typed table's tag alone, as a resolver (the rest is resolved later)."""

    def __init__(self, tagged):
        self.tagged = tagged

    def resolve(self, values, owner=""):
        return self.tagged.tag_of(values, owner)


def _err(source, where, msg):
    return ConfigError(f"{source}: {where}: {msg}", source=source, table=where, reason=msg)


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def experiment_config(base: dict, controller: dict, scen: dict) -> tuple[dict, list | None]:
    """The experiment config dict of one pair, and its rail force (or None)."""
    from ..controllers import CONTROLLERS

    cfg = copy.deepcopy(base)
    cfg["controller"] = copy.deepcopy(controller)
    for t in SCENARIO_TABLES:
        if t in scen:
            cfg[t] = copy.deepcopy(scen[t]) if t == "trajectory" else \
                _merge(cfg.get(t) or {}, scen[t])
    if scen.get("payload") is not None:
        robot = cfg.setdefault("robot", {})
        believed = robot.get("m_load", 0.0)
        robot["m_load"] = believed + scen["payload"]
        cls = CONTROLLERS.get(controller.get("type"))
        if cls is not None and cls.has_model:
            mr = cfg["controller"].setdefault("model_robot", {})
            mr.setdefault("m_load", believed)
    if scen.get("force_limit") is not None:
        cfg.setdefault("simulation", {})["force_limit"] = scen["force_limit"]
    return cfg, scen.get("disturbance_force")


def load_compare(path) -> CompareSpec:
    """Read and validate a comparison file (every pair, before anything runs)."""
    from ..config import Experiment

    from ..config import SCHEMA, resolve_table

    p = Path(path)
    d = read_toml(p, "compare")
    plugins.load_document(d, p)
    src = str(p)
    top = resolve_table(COMPARE_FILE, d, src, None)
    options = resolve_table(COMPARE, top["compare"], src, "compare")
    base = top["base"]
    if "controller" in base:
        raise _err(src, "[base] controller", "the controllers belong in [controllers.NAME]")
    ctls = top["controllers"]
    if not ctls:
        raise _err(src, "[controllers]", "missing or empty: give at least one "
                                         "[controllers.NAME] table with a type")
    kinds = SCHEMA.table("controller")
    for cname, ctl in ctls.items():  # the type now; the rest with each pair's experiment
        resolve_table(_Tag(kinds), ctl, src, f"controllers.{cname}")
    scens = top["scenarios"] or {"base": {"description": "the base experiment"}}
    checked = {name: resolve_table(SCENARIO, sc, src, f"scenarios.{name}")
               for name, sc in scens.items()}
    n_pairs = len(ctls) * len(checked)
    if n_pairs > MAX_PAIRS:
        raise _err(src, "[controllers] x [scenarios]",
                   f"{len(ctls)} controllers x {len(checked)} scenarios = {n_pairs:,} runs is more "
                   f"than the limit of {MAX_PAIRS:,}; split the comparison")
    spec = CompareSpec(src, str(d.get("description", "")), options, ctls, checked)
    # every pair, as an experiment: bad input reported by name before any run
    for sname, sc in checked.items():
        for cname, ctl in ctls.items():
            if not isinstance(ctl, dict):
                raise _err(src, f"[controllers.{cname}]", f"must be a table, got {show(ctl)}")
            cfg, f_ext = experiment_config(base, ctl, sc)
            try:
                exp = Experiment.from_dict(cfg, source=f"{src} (controller {cname!r}, "
                                                       f"scenario {sname!r})")
            except ConfigError as exc:
                where = exc.table or ""
                raise ConfigError(
                    f"{src}: scenario {sname!r} with controller {cname!r} cannot run: "
                    f"{('[' + where + '] ') if where else ''}{(exc.key + ': ') if exc.key else ''}"
                    f"{exc.reason}", source=src, table=where, key=exc.key,
                    reason=exc.reason) from None
            spec.plant_type = exp.plant_type
            spec.runs.append(Run(cname, sname, exp.resolved, f_ext, exp))
    _check_work(spec)
    return spec


def _check_work(spec: CompareSpec) -> None:
    """The settling window against every run's duration, and the work and the
    traces' size against their bounds, before anything runs."""
    src, o = spec.source, spec.options
    steps = traces = 0
    for r in spec.runs:
        dur = r.experiment.resolved["simulation"]["duration"]
        if o["window"] >= dur:
            raise _err(src, "[compare] window",
                       f"the settling window of {o['window']:g} s is not shorter than the runs: "
                       f"scenario {r.scenario!r} with controller {r.controller!r} runs "
                       f"{dur:g} s ([simulation] duration), so no sample would be left for "
                       f"the error metrics; give a window shorter than {dur:g} s")
        ticks, n = run_steps(r.experiment)
        steps += n
        traces += ticks // o["trace_every"] + 1
    too_much = work_problem(len(spec.runs), steps, f"{len(spec.controllers)} controllers x "
                                                   f"{len(spec.scenarios)} scenarios")
    if too_much:
        raise _err(src, "[controllers] x [scenarios]", too_much)
    if traces > MAX_TRACE_SAMPLES:
        raise _err(src, "[compare] trace_every",
                   f"trace_every = {o['trace_every']} keeps {traces:,} samples of error traces "
                   f"over the {len(spec.runs)} runs (about {traces * 22 / 1e9:.3g} GB in "
                   f"runs.jsonl); at most {MAX_TRACE_SAMPLES:,} are allowed: raise trace_every")
