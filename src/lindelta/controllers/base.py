"""What a controller is, and the registry that knows them all.

A controller is one module: a subclass of :class:`Controller` that declares

* ``name``: its config name (``[controller] type = "..."``); defining the
  class registers it;
* ``schema``: its parameters, with units, defaults and bounds
  (:class:`lindelta.schema.Schema`);
* ``state_size``: the length of its state vector, and ``initial_state()``;
* ``law``: its compiled law, a function with the fixed signature
  :data:`LAW_SIG` (decorate it with :func:`law`)::

      status = law(t, q, qd, qr, qdr, qddr, params, state, f)

  ``t`` (s), measured ``q`` (3,) m and ``qd`` (3,) m/s, reference ``qr``,
  ``qdr``, ``qddr`` (3,), ``params`` its packed parameters (n,), ``state``
  (state_size,) updated in place, ``f`` (3,) the output force (N), written in
  place; it returns 0, or a non-zero code of its own to stop the run;
* ``pack()``: its parameters as one float64 vector for ``params``.

Because every law has the same signature, the compiled loop takes it as a
function pointer: one loop, compiled and cached once, runs every controller,
including a user's own, written in their own file (see
``docs/architecture.md``). Any other callable ``f = controller(t, q, qd,
ref)`` with ``reset()`` runs in the same loop in Python.

Gains may be a scalar, a 3-vector (a diagonal) or a 3x3 matrix; they must be
symmetric positive definite (positive semi-definite for integral gains).
"""

from __future__ import annotations

from typing import ClassVar, NamedTuple

import numpy as np

from .. import plugins
from .._jit import JIT_ENABLED, kernel, ready
from ..errors import ParameterError
from ..schema import Configurable, Field, Invalid, Schema, gain, optional, registered, \
    scalar_or_vec3

if JIT_ENABLED:
    from numba import types as _t

    _A = _t.float64[::1]
    #: numba signature of every control law
    LAW_SIG = _t.int64(_t.float64, _A, _A, _A, _A, _A, _A, _A, _A)
else:  # pragma: no cover - plain Python
    LAW_SIG = None


def law(fn):
    """Decorator: compile a control law with the fixed signature :data:`LAW_SIG`."""
    return kernel(fn, signature=LAW_SIG)


class JointReference(NamedTuple):
    """Joint reference at one instant: q (3,) m, qd (3,) m/s, qdd (3,) m/s^2."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def gain_matrix(value) -> np.ndarray:
    """A checked gain value (number, 3 numbers or 3x3 rows) as a 3x3 matrix."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.eye(3) * float(arr)
    if arr.shape == (3,):
        return np.diag(arr)
    return np.ascontiguousarray(arr.copy())


def as_gain(value, name: str, allow_zero: bool = False) -> np.ndarray:
    """A 3x3 symmetric positive (semi-)definite gain matrix from a scalar,
    3-vector or 3x3 matrix; ParameterError naming ``name`` otherwise."""
    try:
        return gain_matrix(gain(allow_zero)(value))
    except Invalid as exc:
        raise ParameterError(f"gain {name} {exc}", keys=name, reason=str(exc)) from None


def as_force_limit(value, name: str = "force_limit") -> np.ndarray:
    """Per-actuator force limits (3,), N; None means unlimited (inf)."""
    if value is None:
        return np.full(3, np.inf)
    try:
        v = scalar_or_vec3(positive=True)(value)
    except Invalid as exc:
        raise ParameterError(f"{name} {exc} (N; a positive number or 3 positive numbers)",
                             keys=name, reason=str(exc)) from None
    return np.broadcast_to(np.asarray(v, dtype=float), (3,)).copy()


def gain_text(G: np.ndarray) -> str:
    """A gain as its diagonal when it is diagonal, else the full matrix."""
    if np.count_nonzero(G - np.diag(np.diag(G))) == 0:
        return str(np.diag(G).tolist())
    return str(G.tolist())


#: the parameter every built-in controller shares
FORCE_LIMIT = Field(optional(scalar_or_vec3(positive=True)), None, "N",
                    "clip the controller's command to +-limit")

#: name -> Controller subclass, filled by defining the classes (the built-ins
#: are declared by name in lindelta.controllers and imported on first use)
CONTROLLERS = plugins.registry("controller")


class Controller(Configurable):
    """Base class of compiled controllers (see the module docstring).

    A :class:`~lindelta.schema.Configurable`: a controller that defines no
    ``__init__`` of its own takes its schema's fields by keyword (or
    positionally, in schema order), checked once and set as attributes, and
    ``[controller] type = "its name"`` builds it from the resolved table
    without checking the values again (:meth:`from_config`). Unlike a
    trajectory a controller is mutable (it holds its state and, for the
    built-ins, arrays derived from its arguments), and two controllers are
    equal only when they are the same object.
    """

    __setattr__ = object.__setattr__
    __eq__ = object.__eq__
    __hash__ = object.__hash__

    name: ClassVar[str | None] = None
    schema: ClassVar[Schema] = Schema()
    state_size: ClassVar[int] = 0
    law: ClassVar = None
    #: whether the controller has a dynamic model of its own, built from
    #: ``[controller.model_robot]`` (the robot as the controller believes it)
    has_model: ClassVar[bool] = False
    #: one line for ``lindelta --help`` and docs
    summary: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        name = cls.__dict__.get("name")
        if name is None:
            return
        if not isinstance(name, str) or not name:
            raise TypeError(f"{cls.__qualname__}.name must be a non-empty string")
        if cls.__dict__.get("law") is None:
            raise TypeError(f"controller {cls.__qualname__} declares no law")
        CONTROLLERS.register(cls)
        registered()

    # -- what a subclass provides ------------------------------------------ #
    def pack(self) -> np.ndarray:  # pragma: no cover - abstract
        """The parameters as one float64 vector, as the law reads them."""
        raise NotImplementedError

    def initial_state(self) -> np.ndarray:
        """The state at reset (zeros by default), shape (state_size,)."""
        return np.zeros(self.state_size)

    @classmethod
    def from_config(cls, values: dict, robot, model_robot):
        """An instance from resolved config values (``schema.resolve``).

        ``robot`` is the simulated robot's parameters and ``model_robot`` the
        robot as the controller believes it (``[controller.model_robot]``).
        A controller built by its schema alone (no ``__init__`` of its own)
        takes the values as resolved: they are not checked twice.
        """
        if cls.__init__ is Configurable.__init__:
            return cls.from_resolved(values)
        return cls.from_checked(**values)

    @classmethod
    def from_checked(cls, *args, **kwargs):
        """``cls(*args, **kwargs)`` for arguments that its schema has already
        checked (the values of a resolved ``[controller]`` table): built
        without checking them a second time (:meth:`_check` passes them on)."""
        obj = cls.__new__(cls)
        obj.__dict__["_checked"] = True
        try:
            obj.__init__(*args, **kwargs)
        finally:
            obj.__dict__.pop("_checked", None)
        return obj

    def config(self) -> dict:
        """The fields as plain values, with ``type`` (what a ``[controller]``
        table holds); for a controller whose attributes are its fields."""
        return Configurable.config(self)

    def __repr__(self):
        try:
            return Configurable.__repr__(self)
        except AttributeError:  # attributes that are not its fields
            return object.__repr__(self)

    # -- checks of the arguments: each by its schema field, once ------------ #
    def _check(self, key: str, value):
        """An argument checked by its schema field (ParameterError naming it);
        passed on as it is when the schema has checked it (:meth:`from_checked`)."""
        if self.__dict__.get("_checked"):
            return value
        return self.schema.check(key, value, type(self).__name__)

    def _gain(self, key: str, value) -> np.ndarray:
        """A gain argument, checked by its field, as a 3x3 matrix."""
        return gain_matrix(self._check(key, value))

    def _force_limit(self, value) -> np.ndarray:
        """The ``force_limit`` argument, checked by its field, as (3,) N (inf: none)."""
        v = self._check("force_limit", value)
        return np.full(3, np.inf) if v is None else \
            np.broadcast_to(np.asarray(v, dtype=float), (3,)).copy()

    # -- shared machinery ---------------------------------------------------- #
    @property
    def params(self) -> np.ndarray:
        p = self.__dict__.get("_params")
        if p is None:
            p = np.ascontiguousarray(self.pack(), dtype=np.float64)
            self.__dict__["_params"] = p
        return p

    @property
    def state(self) -> np.ndarray:
        s = self.__dict__.get("_state")
        if s is None:
            s = np.ascontiguousarray(self.initial_state(), dtype=np.float64).copy()
            if s.shape != (self.state_size,):
                raise TypeError(f"{type(self).__name__}.initial_state() has shape {s.shape}, "
                                f"state_size is {self.state_size}")
            self.__dict__["_state"] = s
        return s

    def reset(self) -> None:
        """Back to the initial state."""
        self.state[:] = self.initial_state()

    @property
    def compiled(self) -> bool:
        """Whether the law is compiled (runs in the compiled loop)."""
        return hasattr(type(self).law, "signatures")

    def __call__(self, t, q, qd, ref) -> np.ndarray:
        """f (3,) N for measured (q, qd) and ref = (q, qd, qdd) at time t (s).

        q, qd and the three reference arrays must be 3 numbers each (m, m/s,
        m/s^2); anything else raises ParameterError naming the argument. A
        law that returns a non-zero status gives NaN forces.
        """
        # the hot path: float64 C arrays of shape (3,). The shape is checked
        # here; dtype, layout and dimension by the law's fixed signature
        # (numba's dispatcher raises TypeError otherwise, and the checked
        # path below converts or refuses).
        fast = self.__dict__.get("_fast")
        if fast is None:
            fast = self._fast_path()
        law_, params, state = fast
        try:
            qr, qdr, qddr = ref
            if (q.shape == _S3 and qd.shape == _S3 and qr.shape == _S3 and qdr.shape == _S3
                    and qddr.shape == _S3):
                f = np.empty(3)
                if law_(t, q, qd, qr, qdr, qddr, params, state, f) != 0:
                    f[:] = np.nan
                return f
        except (AttributeError, TypeError, ValueError):
            pass
        return self._call_checked(t, q, qd, ref, law_, params, state)

    def _fast_path(self):
        fast = (ready(type(self).law), self.params, self.state)
        self.__dict__["_fast"] = fast
        return fast

    def _call_checked(self, t, q, qd, ref, law_, params, state) -> np.ndarray:
        """__call__ for any other input: converted to float64 (3,), or refused."""
        try:
            tf = float(t)
        except (TypeError, ValueError):
            raise ParameterError(f"t must be a number (s), got {_short(t)}", keys="t") from None
        try:
            parts = tuple(ref)
        except TypeError:
            parts = ()
        if len(parts) != 3:
            raise ParameterError(f"ref must be (q, qd, qdd) of the reference, 3 arrays of 3 "
                                 f"numbers (m, m/s, m/s^2), got "
                                 f"{f'{len(parts)} items' if parts else _short(ref)}", keys="ref")
        args = []
        for name, x in zip(("q", "qd", "ref.q", "ref.qd", "ref.qdd"), (q, qd) + parts):
            try:
                a = np.ascontiguousarray(x, dtype=np.float64)
            except (TypeError, ValueError):
                a = None
            if a is None or a.shape != _S3:
                got = _short(x) if a is None or isinstance(x, np.ndarray) else \
                    f"{_short(x)} (shape {a.shape})"
                raise ParameterError(f"{name} must be 3 numbers, got {got}", keys=name)
            args.append(a)
        f = np.empty(3)
        if law_(tf, *args, params, state, f) != 0:
            f[:] = np.nan
        return f


_S3 = (3,)


def _short(x) -> str:
    """A value on one line, at most about 80 characters."""
    if isinstance(x, np.ndarray):
        return f"an array of shape {x.shape}"
    text = " ".join(repr(x).split())
    return text if len(text) <= 80 else text[:77] + "..."


def make_controller(name: str, values: dict, robot, model_robot=None) -> Controller:
    """A registered controller from config values (checked by its schema)."""
    cls = CONTROLLERS.get(name)
    if cls is None:
        from .._util import suggest
        raise ParameterError(f"unknown controller {name!r}{suggest(name, CONTROLLERS) or ';'} "
                             f"known: {', '.join(CONTROLLERS)}", keys="type")
    vals = cls.schema.resolve(values, owner="controller")
    return cls.from_config(vals, robot, model_robot if model_robot is not None else robot)
