"""Joint-space controllers: computed torque (eq. 8) and PID.

The controller interface is small::

    f = controller(t, q, qd, ref)   # ref = JointReference(q, qd, qdd)
    controller.reset()

``t`` in s, q (3,) m, qd (3,) m/s, ref arrays (3,), returns f (3,) N. A
controller sees only the measured state and the reference, never the plant;
it keeps only its own state (the PID integral).

Gains may be a scalar, a 3-vector (a diagonal) or a 3x3 matrix; they must be
symmetric positive definite (positive semi-definite for the integral gain).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from . import _kernels as K
from .dynamics import DynamicModel
from .errors import ParameterError


def _f64(x):
    # cheap pass-through for float64 arrays (the hot path), conversion otherwise
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    return np.asarray(x, dtype=np.float64)


class JointReference(NamedTuple):
    """Joint reference at one instant: q (3,) m, qd (3,) m/s, qdd (3,) m/s^2."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class Controller(Protocol):
    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray,
                 ref: JointReference) -> np.ndarray: ...

    def reset(self) -> None: ...


def as_gain(value, name: str, allow_zero: bool = False) -> np.ndarray:
    """A 3x3 symmetric positive (semi-)definite gain matrix from a scalar,
    3-vector or 3x3 matrix; raises ParameterError naming ``name`` otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"gain {name} must be a number, a 3-vector or a 3x3 matrix, "
                             f"got {value!r}") from None
    if arr.ndim == 0:
        G = np.eye(3) * float(arr)
    elif arr.shape == (3,):
        G = np.diag(arr)
    elif arr.shape == (3, 3):
        G = arr.copy()
    else:
        raise ParameterError(f"gain {name} must be a scalar, a 3-vector or a 3x3 matrix, "
                             f"got shape {arr.shape}")
    if not np.isfinite(G).all():
        raise ParameterError(f"gain {name} must be finite, got {G.tolist()}")
    if not np.allclose(G, G.T, rtol=1e-12, atol=1e-12):
        raise ParameterError(f"gain {name} must be symmetric, got {G.tolist()}")
    eig = np.linalg.eigvalsh(G)
    if allow_zero:
        if eig.min() < 0:
            raise ParameterError(f"gain {name} must be positive semi-definite (eigenvalues >= 0), "
                                 f"got eigenvalues {eig.tolist()}")
    elif eig.min() <= 0:
        raise ParameterError(f"gain {name} must be positive definite (eigenvalues > 0), "
                             f"got eigenvalues {eig.tolist()}")
    return np.ascontiguousarray(G)


def _gain_text(G: np.ndarray) -> str:
    """A gain as its diagonal when it is diagonal, else the full matrix."""
    if np.count_nonzero(G - np.diag(np.diag(G))) == 0:
        return str(np.diag(G).tolist())
    return str(G.tolist())


def as_force_limit(value) -> np.ndarray:
    """Per-actuator force limits (3,), N; None means unlimited (inf)."""
    if value is None:
        return np.full(3, np.inf)
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy() \
        if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (3,) or np.isnan(arr).any() or (arr <= 0).any():
        raise ParameterError(f"force_limit must be a positive number or 3 positive numbers (N), "
                             f"got {value!r}")
    return arr


class ComputedTorque:
    """Computed-torque control, eq. (8), with M, c, G of ``model`` at the
    measured state:  f = M(q) [qdd_d + Kv (qd_d - qd) + Kp (q_d - q)] + c + G.

    Parameters
    ----------
    model : DynamicModel
        The controller's own model (model mismatch with the plant is the
        user's choice).
    kp, kv : scalar, (3,) or (3, 3)
        Proportional (1/s^2) and derivative (1/s) gains.
    force_limit : None, float or (3,), N
        Command saturation (the output is clipped to +-limit).
    """

    kind = "ctc"

    def __init__(self, model: DynamicModel, kp, kv, force_limit=None):
        if not isinstance(model, DynamicModel):
            raise ParameterError(f"model must be a DynamicModel, got {type(model).__name__}")
        self.model = model
        self.kp = as_gain(kp, "kp")
        self.kv = as_gain(kv, "kv")
        self.force_limit = as_force_limit(force_limit)
        self._rp = model.robot.packed
        self._coef = np.ascontiguousarray(model.coef)

    def __call__(self, t, q, qd, ref):
        return K.ctc_command(self._rp, self._coef, self.kp, self.kv, self.force_limit,
                             _f64(q), _f64(qd), _f64(ref[0]), _f64(ref[1]), _f64(ref[2]))

    def reset(self):
        pass

    def __repr__(self):
        return (f"ComputedTorque({self.model!r}, kp={_gain_text(self.kp)}, "
                f"kv={_gain_text(self.kv)}, force_limit={self.force_limit.tolist()})")


class PID:
    """Joint-space PID, f = Kp e + Ki int(e) dt + Kd e', e = q_d - q, without
    gravity compensation. e' = qd_d - qd from the measured velocity; the
    integral is advanced by the time since the previous call (backward Euler).
    With a force limit the output is clipped and the integral is not advanced
    in a saturated component that the error drives further (conditional
    integration anti-windup). The anti-windup knows only this limit: an
    actuator limit given to :func:`lindelta.simulate` (``force_limit``) is
    hardware the controller does not know about, and a PID without its own
    limit winds up against it, as a real one would.
    """

    kind = "pid"

    def __init__(self, kp, ki, kd, force_limit=None):
        self.kp = as_gain(kp, "kp")
        self.ki = as_gain(ki, "ki", allow_zero=True)
        self.kd = as_gain(kd, "kd", allow_zero=True)
        self.force_limit = as_force_limit(force_limit)
        self.reset()

    def reset(self):
        self.integral = np.zeros(3)
        self._t_prev = None

    def __call__(self, t, q, qd, ref):
        dt = 0.0 if self._t_prev is None else float(t) - self._t_prev
        self._t_prev = float(t)
        f, self.integral = K.pid_command(self.kp, self.ki, self.kd, self.force_limit,
                                         _f64(q), _f64(qd), _f64(ref[0]), _f64(ref[1]),
                                         self.integral, dt)
        return f

    def __repr__(self):
        return (f"PID(kp={_gain_text(self.kp)}, ki={_gain_text(self.ki)}, "
                f"kd={_gain_text(self.kd)}, force_limit={self.force_limit.tolist()})")
