"""A finite Fourier series per task-space axis: the exciting trajectory of
dynamic identification (``lindelta excite``, :mod:`lindelta.identification.excitation`).

Per axis j (x, y, z), with ``w = 2 pi / period`` and k = 1..K:

    p_j(t)   = c_j + sum_k [ a_jk / (k w) sin(k w t) - b_jk / (k w) cos(k w t) ]
    pd_j(t)  = sum_k [ a_jk cos(k w t) + b_jk sin(k w t) ]
    pdd_j(t) = sum_k k w [ b_jk cos(k w t) - a_jk sin(k w t) ]

``sum_k a_jk = 0`` and ``sum_k k b_jk = 0`` (checked) make it start, and end
every period, at rest with zero acceleration.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from ..errors import ParameterError
from ..schema import Field, Invalid, Schema, finite_real, real, vec3
from .base import Trajectory, as_times


@kernel
def fourier_batch(center, A, B, omega, t):
    """(p, pd, pdd), each (N, 3), of the series at times t (N,)."""
    n = t.shape[0]
    nk = A.shape[1]
    P = np.empty((n, 3))
    PD = np.empty((n, 3))
    PDD = np.empty((n, 3))
    for m in range(n):
        for j in range(3):
            x = center[j]
            v = 0.0
            a = 0.0
            for k in range(nk):
                kw = (k + 1) * omega
                s = np.sin(kw * t[m])
                c = np.cos(kw * t[m])
                x += (A[j, k] * s - B[j, k] * c) / kw
                v += A[j, k] * c + B[j, k] * s
                a += kw * (B[j, k] * c - A[j, k] * s)
            P[m, j] = x
            PD[m, j] = v
            PDD[m, j] = a
    return P, PD, PDD


def _coefficients():
    """Three rows (x, y, z) of K >= 1 finite numbers each, as a (3, K) array."""
    def check(v):
        rows = v.tolist() if isinstance(v, np.ndarray) else v
        if not isinstance(rows, (list, tuple)) or len(rows) != 3:
            raise Invalid(f"must be 3 rows (x, y, z) of K numbers, got {str(v)[:80]}")
        out = []
        for i, r in enumerate(rows):
            if not isinstance(r, (list, tuple)) or not r:
                raise Invalid(f"row {i} must be a non-empty list of numbers, got {str(r)[:80]}")
            try:
                out.append([finite_real(x) for x in r])
            except Invalid as exc:
                raise Invalid(f"row {i} {exc}") from None
        if len({len(r) for r in out}) != 1:
            raise Invalid(f"rows must have the same length, got {[len(r) for r in out]}")
        return np.array(out)
    check.kind = "3 rows of K numbers"
    return check


class FourierExcitation(Trajectory):
    """Fourier series per axis (module docstring).

    Fields: ``center`` (3,) m, ``a`` and ``b`` (3, K) m/s (axis by harmonic),
    ``period`` s.
    """

    name = "fourier"
    summary = "finite Fourier series per axis (exciting trajectory for identification)"
    schema = Schema(
        center=Field(vec3(), (0.0, 0.0, 0.5), "m", "offset c of the series per axis"),
        a=Field(_coefficients(), [[0.0], [0.0], [0.0]], "m/s",
                "cosine velocity amplitudes a_jk, one row per axis"),
        b=Field(_coefficients(), [[0.0], [0.0], [0.0]], "m/s",
                "sine velocity amplitudes b_jk, one row per axis"),
        period=Field(real(positive=True), 5.0, "s", "period of the base harmonic"),
    )

    def validate(self):
        A, B = np.asarray(self.a), np.asarray(self.b)
        if A.shape != B.shape:
            raise ParameterError(f"FourierExcitation: a and b must have the same shape, got "
                                 f"{A.shape} and {B.shape}", keys=("a", "b"))
        k = np.arange(1, A.shape[1] + 1)
        if np.abs(A.sum(axis=1)).max() > 1e-9 or np.abs(B @ k).max() > 1e-9:
            raise ParameterError(
                "FourierExcitation: the coefficients must satisfy sum_k a_jk = 0 and "
                "sum_k k b_jk = 0 for each axis (start at rest); got "
                f"{np.round(A.sum(axis=1), 9).tolist()} and {np.round(B @ k, 9).tolist()}",
                keys=("a", "b"))
        object.__setattr__(self, "_c", np.ascontiguousarray(self.center, dtype=float))

    @property
    def harmonics(self) -> int:
        return int(np.asarray(self.a).shape[1])

    @property
    def omega(self) -> float:
        """Base angular frequency 2 pi / period, rad/s."""
        return 2.0 * math.pi / self.period

    @property
    def duration_hint(self) -> float:
        return float(self.period)

    @property
    def start(self) -> np.ndarray:
        """p(0), m: where the robot must be, at rest, when the path starts."""
        return self.evaluate([0.0])[0][0]

    def evaluate(self, t):
        """(p, pd, pdd), each (N, 3) in m, m/s, m/s^2, at times t (N,) s."""
        return fourier_batch(self._c, np.ascontiguousarray(self.a),
                             np.ascontiguousarray(self.b), self.omega, as_times(t))

    @classmethod
    def from_free(cls, center, free, harmonics: int, period: float) -> "FourierExcitation":
        """Build from the free coefficients: ``free`` (3, 2 (K - 1)) holds a_j2..K
        then b_j2..K per axis; a_j1 and b_j1 follow from the rest constraints."""
        A, B = complete(np.asarray(free, dtype=float).reshape(3, 2 * (harmonics - 1)), harmonics)
        return cls(center=[float(x) for x in center], a=A, b=B, period=period)

    def to_dict(self) -> dict:
        return self.config()


def complete(free: np.ndarray, K_: int):
    """(A, B) (3, K) from the free coefficients (3, 2 (K - 1)): a_j1 and b_j1
    chosen so that sum_k a_jk = 0 and sum_k k b_jk = 0."""
    n = K_ - 1
    A = np.empty((3, K_))
    B = np.empty((3, K_))
    A[:, 1:] = free[:, :n]
    B[:, 1:] = free[:, n:]
    k = np.arange(2, K_ + 1)
    A[:, 0] = -A[:, 1:].sum(axis=1)
    B[:, 0] = -(B[:, 1:] * k).sum(axis=1)
    return A, B
