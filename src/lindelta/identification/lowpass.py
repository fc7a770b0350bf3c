"""The zero-phase Butterworth low-pass of ``identify``, without scipy.signal.

Importing ``scipy.signal`` takes 1.5-4 s on a shared machine (most of
``identify``'s start-up) for two functions; this module computes the same
two: :func:`butter_sos` is ``scipy.signal.butter(order, cutoff, fs=fs,
output="sos")`` for a low-pass, and :func:`sosfiltfilt` is
``scipy.signal.sosfiltfilt(sos, x, axis=0)`` (odd padding of ``3 * ntaps``
samples, initial conditions from the steady state of a step). Both follow
SciPy's published algorithms step by step, so the results agree with
SciPy's to rounding (``tests/test_identification_lowpass.py`` compares them).

Design (SciPy's ``buttap`` -> ``lp2lp_zpk`` -> ``bilinear_zpk`` ->
``zpk2sos``): the analog prototype's poles ``-exp(i pi m / (2 N))``,
m = -N+1, -N+3, ..., N-1, scaled by the pre-warped cut-off
``w = 4 tan(pi Wn / 2)`` (Wn = cutoff / Nyquist, the bilinear transform at
fs = 2), mapped by ``z = (4 + s) / (4 - s)``; all N zeros at z = -1; gain
``w^N / prod(4 - s_p)`` (real part). Second-order sections pair each
complex pole with its conjugate; the sections are ordered with the poles
farthest from the unit circle first, the gain on the first (SciPy's
"nearest" pairing, which for zeros all at -1 pairs only poles). An odd
order's real pole gets its own section, zeros at -1 and 0 (SciPy moves
that zero at 0 to the section nearest the unit circle: the same filter,
the coefficients arranged differently).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel


def butter_sos(order: int, cutoff: float, fs: float) -> np.ndarray:
    """Second-order sections (n, 6) of a digital Butterworth low-pass of
    ``order`` with cut-off ``cutoff`` Hz at sample rate ``fs`` Hz."""
    n = int(order)
    if n < 1:
        raise ValueError(f"order must be >= 1, got {order!r}")
    wn = 2.0 * float(cutoff) / float(fs)
    if not 0.0 < wn < 1.0:
        raise ValueError(f"cutoff must be in (0, fs/2), got {cutoff!r} at fs {fs!r}")
    m = np.arange(-n + 1, n, 2)
    p = -np.exp(1j * np.pi * m / (2 * n))          # buttap
    warped = 2.0 * 2.0 * math.tan(math.pi * wn / 2.0)
    p = warped * p                                  # lp2lp_zpk (no zeros)
    k = warped ** n
    fs2 = 2.0 * 2.0
    pd = (fs2 + p) / (fs2 - p)                      # bilinear_zpk
    k = float(k * np.real(1.0 / np.prod(fs2 - p)))
    # zpk2sos, pairing "nearest": poles by distance from the unit circle,
    # the closest in the last section
    real = pd[np.abs(pd.imag) <= 0]
    cplx = pd[pd.imag > 0]
    n_sec = (n + 1) // 2
    sos = np.zeros((n_sec, 6))
    order_c = np.argsort(np.abs(1.0 - np.abs(cplx)))[::-1]     # farthest first
    secs = []
    for pr in real:                                 # the real pole of an odd order
        secs.append(((1.0, 1.0, 0.0), (1.0, -float(pr.real), 0.0), abs(1.0 - abs(pr))))
    for c in cplx[order_c]:
        secs.append(((1.0, 2.0, 1.0), tuple(np.poly([c, c.conjugate()]).real),
                     abs(1.0 - abs(c))))
    secs.sort(key=lambda s: -s[2])                  # stable: farthest from the circle first
    for i, (b, a, _) in enumerate(secs):
        sos[i, :3] = b
        sos[i, 3:] = a
    sos[0, :3] *= k
    return sos


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """Initial states (n, 2) of the sections for a unit step's steady state
    (SciPy's ``sosfilt_zi``: each section's ``lfilter_zi`` times the DC gain
    of the sections before it)."""
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s in range(sos.shape[0]):
        b, a = sos[s, :3], sos[s, 3:]
        # lfilter_zi: (I - companion(a).T) zi = b[1:] - a[1:] b[0]
        iminus = np.array([[1.0 + a[1], -1.0], [a[2], 1.0]])
        zi[s] = scale * np.linalg.solve(iminus, b[1:] - a[1:] * b[0])
        scale *= b.sum() / a.sum()
    return zi


@kernel
def _sosfilt(sos, x, zi):
    """Filter the columns of ``x`` (n, m) in place through the sections
    (direct form II transposed, SciPy's ``_sosfilt`` loop); ``zi`` (m, s, 2)
    holds the states and is updated."""
    n, m = x.shape
    ns = sos.shape[0]
    for j in range(m):
        for i in range(n):
            x_cur = x[i, j]
            for s in range(ns):
                x_new = sos[s, 0] * x_cur + zi[j, s, 0]
                zi[j, s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[j, s, 1]
                zi[j, s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
                x_cur = x_new
            x[i, j] = x_cur


def sosfiltfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Forward-backward filter of the columns of ``x`` (n, m) (or a 1-D
    ``x``) through ``sos``: SciPy's ``sosfiltfilt(sos, x, axis=0)`` with its
    defaults (odd extension of ``3 * ntaps`` samples at each end)."""
    sos = np.ascontiguousarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    one_d = x.ndim == 1
    x2 = x.reshape(-1, 1) if one_d else x
    ntaps = 2 * sos.shape[0] + 1
    ntaps -= min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    edge = 3 * ntaps
    if x2.shape[0] <= edge:
        raise ValueError(f"the input must be longer than {edge} samples, got {x2.shape[0]}")
    # odd extension (scipy.signal._arraytools.odd_ext)
    left = 2 * x2[:1] - x2[edge:0:-1]
    right = 2 * x2[-1:] - x2[-2:-(edge + 2):-1]
    ext = np.ascontiguousarray(np.concatenate([left, x2, right], axis=0))
    zi = sosfilt_zi(sos)
    z = np.ascontiguousarray(zi[None, :, :] * ext[0][:, None, None])
    _sosfilt(sos, ext, z)
    y = np.ascontiguousarray(ext[::-1])
    z = np.ascontiguousarray(zi[None, :, :] * y[0][:, None, None])
    _sosfilt(sos, y, z)
    y = y[::-1][edge:-edge]
    return np.ascontiguousarray(y.reshape(-1) if one_d else y)
