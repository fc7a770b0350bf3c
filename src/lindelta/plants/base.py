"""What a plant is, and the registry that knows them all.

A plant is the simulated robot behind one small interface. It is one module:
a subclass of :class:`Plant` that declares

* ``name``: its config name (``[plant] type = "..."``); defining the class
  registers it;
* ``schema``: its options, with units, defaults and bounds
  (``physics_dt`` and the rail friction are shared by all plants);
* ``diagnostics``: names of the per-sample numbers its ``read`` logs;
* ``read`` and ``step``: compiled functions with the fixed signatures
  :data:`READ_SIG` and :data:`STEP_SIG`::

      status = read(pf, pi, q, qd, p, diag, info)
      status = step(pf, pi, f, fe, n, f_applied, info)

  ``pf`` (float64) and ``pi`` (int64) are the plant's packed parameters and
  state (whatever it needs, owned by the instance); ``read`` writes the true
  slider positions ``q`` (3,) m and velocities ``qd`` (3,) m/s, the platform
  position ``p`` (3,) m and ``diag``; ``step`` advances ``n`` physics steps
  with the actuator forces ``f`` (3,) N and the external rail forces ``fe``
  (3,) N held, and writes the actuator force the engine really applied
  (after its own actuator limits, which never clip ``fe``) into
  ``f_applied``. ``fe`` is a force along each rail that the controller does
  not know (a disturbance, a spring, a cable): the sliders feel f + fe. Both
  return a code of :mod:`lindelta.status` (numbers for the message in
  ``info``);
* ``_build()``: engine set-up from ``self.robot`` and ``self.options``
  (filling ``self.pf``, ``self.pi``), and ``reset(q, qd)``.

The loop (:mod:`lindelta.simulation`) calls ``read`` and ``step`` through
function pointers, so a plant never imports the loop, and the one compiled
loop serves every plant.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .. import plugins, status as S
from .._jit import JIT_ENABLED, ready
from ..errors import ParameterError, WorkspaceError
from ..params import RobotParams
from ..schema import Field, Schema, real, registered, scalar_or_vec3

if JIT_ENABLED:
    from numba import types as _t

    _A = _t.float64[::1]
    _I = _t.int64[::1]
    READ_SIG = _t.int64(_A, _I, _A, _A, _A, _A, _A)
    STEP_SIG = _t.int64(_A, _I, _A, _A, _t.int64, _A, _A)
else:  # pragma: no cover
    READ_SIG = STEP_SIG = None

#: name -> Plant subclass (the built-ins are declared by name in
#: lindelta.plants and imported on first use: MuJoCo when "mujoco" is asked for)
PLANTS = plugins.registry("plant")

#: the options every plant has
COMMON = Schema(
    physics_dt=Field(real(positive=True), 1e-3, "s", "physics step; must divide the control "
                                                     "period"),
    viscous=Field(scalar_or_vec3(nonneg=True), 0.0, "N s/m", "viscous friction on each rail"),
    coulomb=Field(scalar_or_vec3(nonneg=True), 0.0, "N", "Coulomb friction on each rail"),
)


def three(value) -> np.ndarray:
    """A checked number or list of 3 as a (3,) float array."""
    return np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()


class Plant:
    """Base class of plants (see the module docstring)."""

    name: ClassVar[str | None] = None
    schema: ClassVar[Schema] = COMMON
    diagnostics: ClassVar[tuple] = ()
    read: ClassVar = None
    step_fn: ClassVar = None
    #: control ticks per compiled chunk (between two looks at Ctrl-C)
    chunk_ticks: ClassVar[int] = 1000
    #: largest physics step, s
    max_physics_dt: ClassVar[float] = 0.1
    summary_text: ClassVar[str] = ""
    #: a few words for tables and titles (default: the name)
    label: ClassVar[str | None] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        name = cls.__dict__.get("name")
        if name is None:
            return
        PLANTS.register(cls)
        registered()
        if cls.__dict__.get("label") is None:
            cls.label = name

    def __init__(self, robot: RobotParams, **options):
        self._setup(robot, self.schema.resolve(options, owner=f"plant {self.name}"))

    @classmethod
    def from_resolved(cls, robot: RobotParams, options: dict) -> "Plant":
        """The plant of options its schema has resolved already (a ``[plant]``
        table read by :mod:`lindelta.config`): each value is checked once."""
        plant = cls.__new__(cls)
        plant._setup(robot, dict(options))
        return plant

    def _setup(self, robot: RobotParams, options: dict) -> None:
        if not isinstance(robot, RobotParams):
            raise ParameterError(f"robot must be a RobotParams, got {type(robot).__name__}")
        self.robot = robot
        self.options = options
        dt = self.options["physics_dt"]
        if dt > self.max_physics_dt:
            raise ParameterError(f"physics_dt must be in (0, {self.max_physics_dt:g}] s for plant "
                                 f"{self.name!r}, got {dt:g}", keys="physics_dt",
                                 reason=f"must be in (0, {self.max_physics_dt:g}] s for type = "
                                        f"{self.name!r}, got {dt:g}")
        self.viscous = three(self.options["viscous"])
        self.coulomb = three(self.options["coulomb"])
        self.info = np.zeros(6)
        self._build()

    # -- what a subclass provides ------------------------------------------ #
    def _build(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self, q, qd) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def check_chunk(self, t0: float, t1: float) -> str | None:
        """Called between compiled chunks: a failure the engine reported
        outside the step's status (e.g. a warning counter), or None."""
        return None

    def settings(self) -> dict:
        """What describes the plant in results.json."""
        return {"name": self.name, "physics_dt": self.physics_dt,
                "viscous_n_s_per_m": self.viscous.tolist(), "coulomb_n": self.coulomb.tolist(),
                "options": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                            for k, v in self.options.items()},
                "robot": self.robot.to_dict()}

    def summary(self, extra: dict | None = None) -> dict:
        """Run-level diagnostics from the logged per-sample ones."""
        out = {}
        for k, v in (extra or {}).items():
            v = np.asarray(v)
            finite = v[np.isfinite(v)]
            out[f"max_{k}"] = float(finite.max()) if finite.size else None
        return out

    # -- shared machinery ---------------------------------------------------- #
    @property
    def physics_dt(self) -> float:
        return float(self.options["physics_dt"])

    @property
    def compiled(self) -> bool:
        return hasattr(type(self).read, "signatures") and hasattr(type(self).step_fn,
                                                                  "signatures")

    def measure(self):
        """(q, qd, p): slider positions and velocities (3,), platform position (3,)."""
        q, qd, p = np.empty(3), np.empty(3), np.empty(3)
        diag = np.empty(max(1, len(self.diagnostics)))
        st = ready(type(self).read)(self.pf, self.pi, q, qd, p, diag, self.info)
        if st == S.DIVERGED:
            p[:] = np.nan
        return q, qd, p

    def sample_diagnostics(self) -> dict:
        q, qd, p = np.empty(3), np.empty(3), np.empty(3)
        diag = np.empty(max(1, len(self.diagnostics)))
        ready(type(self).read)(self.pf, self.pi, q, qd, p, diag, self.info)
        return {k: float(diag[i]) for i, k in enumerate(self.diagnostics)}

    def step(self, f, n: int = 1, external=None):
        """n physics steps with actuator forces f (3,) N and external rail
        forces ``external`` (3,) N (default none) held. Returns None or a
        failure message."""
        fa = np.empty(3)
        fe = np.zeros(3) if external is None else three(external)
        st = ready(type(self).step_fn)(self.pf, self.pi, np.ascontiguousarray(f, dtype=float),
                                       fe, int(n), fa, self.info)
        if st == S.OK:  # the state reached must be a valid one too
            q, qd, p = np.empty(3), np.empty(3), np.empty(3)
            diag = np.empty(max(1, len(self.diagnostics)))
            st = ready(type(self).read)(self.pf, self.pi, q, qd, p, diag, self.info)
        if st != S.OK:
            return S.message(st, float("nan"), self.info).replace(" at t = nan s", "")
        return None


def make_plant(name: str, robot, resolved: bool = False, **options) -> Plant:
    """Plant by name (``PLANTS``), e.g. ``"rigid-rod"`` or ``"mujoco"``;
    ``resolved``: the options are the plant's schema's resolution already
    (a ``[plant]`` table from a file), not checked again."""
    cls = PLANTS.get(name)
    if cls is None:
        from .._util import suggest
        raise ParameterError(f"unknown plant {name!r}{suggest(name, PLANTS) or ';'} allowed: "
                             f"{', '.join(sorted(PLANTS))}", keys="type")
    return cls.from_resolved(robot, options) if resolved else cls(robot, **options)


def check_reset_state(q, qd):
    q = np.array(q, dtype=float).reshape(3)
    qd = np.array(qd, dtype=float).reshape(3)
    if not (np.isfinite(q).all() and np.isfinite(qd).all()):
        raise WorkspaceError(f"reset state must be finite, got q = {q.tolist()}, "
                             f"qd = {qd.tolist()}")
    return q, qd
