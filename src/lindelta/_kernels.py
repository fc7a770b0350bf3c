"""Per-sample math of lindelta as plain functions on float arrays.

These functions are the single source of lindelta's numerics. They take the
packed robot vector ``rp`` (layout :data:`lindelta.params.PACK_FIELDS`), float
arrays of shape (3,) or (3, 3) and floats, and contain no Python objects, so
:func:`lindelta._jit.kernel` compiles them with numba; with JIT disabled the
very same code runs as plain numpy (the reference implementation).

Conventions (docs/conventions.md): rails along u = e_z; ``D_i - C_i = P - R e_i - q_i e_z``
with ``R = a - c - d``. The derivations are in ``docs/derivations.md``.

Status codes returned by the kernels:
0 ok, 1 no real solution (forward/inverse kinematics), 2 singular Jacobian.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel

OK = 0
NO_SOLUTION = 1
SINGULAR = 2

# --------------------------------------------------------------------------- #
# small linear algebra


@kernel(inline=True)
def inv3_into(A, out):
    """``out`` = A^-1 of a 3x3 matrix by its adjugate (NaN if singular);
    returns the determinant. ``out`` must not be ``A``."""
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    c00 = e * i - f * h
    c01 = f * g - d * i
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    if det == 0.0 or not np.isfinite(det):
        out[:, :] = np.nan
        return det
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[0, 1] = (c * h - b * i) * r
    out[0, 2] = (b * f - c * e) * r
    out[1, 0] = c01 * r
    out[1, 1] = (a * i - c * g) * r
    out[1, 2] = (c * d - a * f) * r
    out[2, 0] = c02 * r
    out[2, 1] = (b * g - a * h) * r
    out[2, 2] = (a * e - b * d) * r
    return det


@kernel(inline=True)
def inv3(A):
    """Inverse and determinant of a 3x3 matrix by its adjugate."""
    out = np.empty((3, 3))
    det = inv3_into(A, out)
    return out, det


@kernel(inline=True)
def matvec3_into(A, x, y):
    """y = A x for a 3x3 A (y must not be x)."""
    for i in range(3):
        y[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]


@kernel(inline=True)
def matvec3(A, x):
    y = np.empty(3)
    matvec3_into(A, x, y)
    return y


# --------------------------------------------------------------------------- #
# kinematics


@kernel
def ik(rp, p):
    """Inverse kinematics. Returns (q, status); q_i = z - sqrt(L^2 - |r_i|^2)."""
    R = rp[0]
    L = rp[1]
    q = np.empty(3)
    status = OK
    for i in range(3):
        rx = p[0] - R * rp[2 + 2 * i]
        ry = p[1] - R * rp[3 + 2 * i]
        s = L * L - rx * rx - ry * ry
        if s <= 0.0 or not np.isfinite(s):
            q[i] = np.nan
            status = NO_SOLUTION
        else:
            q[i] = p[2] - np.sqrt(s)
    return q, status


@kernel(inline=True)
def fk_into(rp, q, p):
    """Forward kinematics into ``p`` (3,); returns the status (see :func:`fk`)."""
    R = rp[0]
    L = rp[1]
    # sphere centres S_1 (origin of the local frame), S_2, S_3
    c1x, c1y, c1z = R * rp[2], R * rp[3], q[0]
    exx, exy, exz = R * rp[4] - c1x, R * rp[5] - c1y, q[1] - c1z
    dd = np.sqrt(exx * exx + exy * exy + exz * exz)
    if not dd > 0.0:
        p[:] = np.nan
        return SINGULAR
    exx, exy, exz = exx / dd, exy / dd, exz / dd
    tx, ty, tz = R * rp[6] - c1x, R * rp[7] - c1y, q[2] - c1z
    i = exx * tx + exy * ty + exz * tz
    eyx, eyy, eyz = tx - i * exx, ty - i * exy, tz - i * exz
    j = np.sqrt(eyx * eyx + eyy * eyy + eyz * eyz)
    if not j > 0.0:
        p[:] = np.nan
        return SINGULAR
    eyx, eyy, eyz = eyx / j, eyy / j, eyz / j
    ezx = exy * eyz - exz * eyy
    ezy = exz * eyx - exx * eyz
    ezz = exx * eyy - exy * eyx
    x = 0.5 * dd
    y = (i * i + j * j - 2.0 * i * x) / (2.0 * j)
    z2 = L * L - x * x - y * y
    if not z2 >= 0.0:
        p[:] = np.nan
        return NO_SOLUTION
    z = np.sqrt(z2)
    if ezz < 0.0:
        z = -z
    p[0] = c1x + x * exx + y * eyx + z * ezx
    p[1] = c1y + x * exy + y * eyy + z * ezy
    p[2] = c1z + x * exz + y * eyz + z * ezz
    return OK


@kernel
def fk(rp, q):
    """Forward kinematics: intersection of the three spheres |P - S_i| = L.

    ``S_i = (R e_i, q_i)``. Of the two intersections the one with the larger z
    is taken (platform farther from the base than the sliders). Returns
    (p, status). Written with scalars (no temporary arrays): it runs in every
    dynamics evaluation.
    """
    p = np.empty(3)
    return p, fk_into(rp, q, p)


@kernel(inline=True)
def jac_into(rp, p, q, J):
    """Jacobian into ``J`` (3, 3); returns the status (see :func:`jac`)."""
    R = rp[0]
    status = OK
    for i in range(3):
        lx = p[0] - R * rp[2 + 2 * i]
        ly = p[1] - R * rp[3 + 2 * i]
        lz = p[2] - q[i]
        if not lz > 0.0:
            status = SINGULAR
        J[i, 0] = lx / lz
        J[i, 1] = ly / lz
        J[i, 2] = 1.0
    return status


@kernel(inline=True)
def jac(rp, p, q):
    """Jacobian J (qd = J pd), rows l_i^T / (l_i . u). Returns (J, status)."""
    J = np.empty((3, 3))
    return J, jac_into(rp, p, q, J)


@kernel(inline=True)
def bias(p, q, pd, qd):
    """Acceleration bias h (qdd = J pdd + h), h_i = |pd - qd_i u|^2 / (L l_i.u).

    Uses ``L l_i . u = p_z - q_i`` and needs ``qd = J pd`` consistent with pd.
    """
    h = np.empty(3)
    bias_into(p, q, pd, qd, h)
    return h


@kernel(inline=True)
def bias_into(p, q, pd, qd, h):
    """:func:`bias` into ``h`` (3,)."""
    for i in range(3):
        vx = pd[0]
        vy = pd[1]
        vz = pd[2] - qd[i]
        h[i] = (vx * vx + vy * vy + vz * vz) / (p[2] - q[i])


# --------------------------------------------------------------------------- #
# dynamics, both models through one coefficient vector
#
# coef = (alpha, beta, gamma, sigma, pi):
#   M = alpha I + beta J^-T J^-1 + gamma (U J^-1 + J^-T U^T)
#   c = -(beta J^-T + gamma U) J^-1 h
#   G = -sigma U g - pi J^-T g
# with U the 3x3 matrix whose rows are u_i^T = e_z^T (docs/derivations.md).


@kernel(inline=True)
def terms_at_into(rp, coef, p, q, qd, J, Ji, M, c, G, pd):
    """:func:`terms_at` into M (3, 3), c, G, pd (3,), with J, Ji (3, 3) as
    scratch (J and J^-1 on return); returns the status."""
    alpha, beta, gamma, sigma, pim = coef[0], coef[1], coef[2], coef[3], coef[4]
    status = jac_into(rp, p, q, J)
    det = inv3_into(J, Ji)
    if status != OK or not np.isfinite(det):
        status = SINGULAR
    matvec3_into(Ji, qd, pd)
    # h_i = |pd - qd_i u|^2 / (p_z - q_i), then a = J^-1 h
    h0 = (pd[0] * pd[0] + pd[1] * pd[1] + (pd[2] - qd[0]) ** 2) / (p[2] - q[0])
    h1 = (pd[0] * pd[0] + pd[1] * pd[1] + (pd[2] - qd[1]) ** 2) / (p[2] - q[1])
    h2 = (pd[0] * pd[0] + pd[1] * pd[1] + (pd[2] - qd[2]) ** 2) / (p[2] - q[2])
    a0 = Ji[0, 0] * h0 + Ji[0, 1] * h1 + Ji[0, 2] * h2
    a1 = Ji[1, 0] * h0 + Ji[1, 1] * h1 + Ji[1, 2] * h2
    a2 = Ji[2, 0] * h0 + Ji[2, 1] * h1 + Ji[2, 2] * h2
    g0, g1, g2 = rp[14], rp[15], rp[16]
    for r in range(3):
        for k in range(r, 3):
            s = Ji[0, r] * Ji[0, k] + Ji[1, r] * Ji[1, k] + Ji[2, r] * Ji[2, k]
            M[r, k] = beta * s + gamma * (Ji[2, k] + Ji[2, r])
            M[k, r] = M[r, k]
        M[r, r] += alpha
        # (J^-T a)_r and (J^-T g)_r
        jta = Ji[0, r] * a0 + Ji[1, r] * a1 + Ji[2, r] * a2
        jtg = Ji[0, r] * g0 + Ji[1, r] * g1 + Ji[2, r] * g2
        c[r] = -(beta * jta + gamma * a2)
        G[r] = -sigma * g2 - pim * jtg
    return status


@kernel
def terms_at(rp, coef, p, q, qd):
    """(M, c, G, pd, status) at a known platform position p."""
    J = np.empty((3, 3))
    Ji = np.empty((3, 3))
    M = np.empty((3, 3))
    c = np.empty(3)
    G = np.empty(3)
    pd = np.empty(3)
    status = terms_at_into(rp, coef, p, q, qd, J, Ji, M, c, G, pd)
    return M, c, G, pd, status


#: scratch layout of the allocation-free dynamics (a (6, 3, 3) array W):
#: W[0] J, W[1] J^-1, W[2] M, W[3] M^-1, W[4] rows p, c, G, W[5] rows pd, b, ff
N_WORK = 6


@kernel(inline=True)
def terms_into(rp, coef, q, qd, W):
    """:func:`terms` into the scratch ``W`` (layout at :data:`N_WORK`): M in
    W[2], p, c, G in W[4], pd in W[5, 0]; all NaN where q has no forward
    kinematics. Returns the status."""
    status = fk_into(rp, q, W[4, 0])
    if status != OK:
        W[2, :, :] = np.nan
        W[4, 1:, :] = np.nan
        W[5, 0, :] = np.nan
        return status
    return terms_at_into(rp, coef, W[4, 0], q, qd, W[0], W[1], W[2], W[4, 1], W[4, 2],
                         W[5, 0])


@kernel(inline=True)
def terms(rp, coef, q, qd):
    """(M, c, G, p, pd, status) at joint state (q, qd), p by forward kinematics."""
    W = np.empty((N_WORK, 3, 3))
    status = terms_into(rp, coef, q, qd, W)
    return W[2].copy(), W[4, 1].copy(), W[4, 2].copy(), W[4, 0].copy(), W[5, 0].copy(), status


@kernel(inline=True)
def solve3(M, b):
    Mi, det = inv3(M)
    return matvec3(Mi, b)


@kernel(inline=True)
def forward_dyn_into(rp, coef, q, qd, f, qdd, W):
    """qdd = M^-1 (f - c - G) into ``qdd``, with the scratch ``W``
    (:data:`N_WORK`); returns the status. No array is allocated: this runs
    four times per physics step of the rigid-rod plant."""
    status = terms_into(rp, coef, q, qd, W)
    b = W[5, 1]
    for i in range(3):
        b[i] = f[i] - W[4, 1, i] - W[4, 2, i]
    inv3_into(W[2], W[3])
    matvec3_into(W[3], b, qdd)
    return status


@kernel
def energy(rp, coef_e, q, qd):
    """Kinetic + potential energy of the rigid-rod robot (docs/derivations.md).

    ``coef_e`` = (alpha, beta, gamma, sigma, pi) of the rigid-rod model; T =
    qd^T M qd / 2 and V = -sigma g.(sum q_i u) - pi g.P (constants dropped).
    """
    M, c, G, p, pd, status = terms(rp, coef_e, q, qd)
    T = 0.5 * (qd[0] * (M[0, 0] * qd[0] + M[0, 1] * qd[1] + M[0, 2] * qd[2])
               + qd[1] * (M[1, 0] * qd[0] + M[1, 1] * qd[1] + M[1, 2] * qd[2])
               + qd[2] * (M[2, 0] * qd[0] + M[2, 1] * qd[1] + M[2, 2] * qd[2]))
    g = rp[14:17]
    V = -coef_e[3] * g[2] * (q[0] + q[1] + q[2]) - coef_e[4] * (g[0] * p[0] + g[1] * p[1] + g[2] * p[2])
    return T + V


# --------------------------------------------------------------------------- #
# plant integration (analytic plant)


@kernel(inline=True)
def plant_accel_into(rp, coef, q, qd, f, visc, coul, v_eps, qdd, W):
    """Slider accelerations with rail friction f_fric = -b qd - Fc tanh(qd / v_eps),
    into ``qdd``, with the scratch ``W`` (:data:`N_WORK`); returns the status."""
    ff = W[5, 2]
    for i in range(3):
        ff[i] = f[i] - visc[i] * qd[i]
        if coul[i] != 0.0:
            ff[i] -= coul[i] * np.tanh(qd[i] / v_eps)
    return forward_dyn_into(rp, coef, q, qd, ff, qdd, W)


@kernel(inline=True)
def plant_accel(rp, coef, q, qd, f, visc, coul, v_eps):
    """Slider accelerations with rail friction f_fric = -b qd - Fc tanh(qd / v_eps).
    Returns (qdd, status)."""
    qdd = np.empty(3)
    W = np.empty((N_WORK, 3, 3))
    status = plant_accel_into(rp, coef, q, qd, f, visc, coul, v_eps, qdd, W)
    return qdd, status


@kernel
def rk4_steps(rp, coef, q0, qd0, f, dt, n, visc, coul, veps):
    """n classical RK4 steps of size dt under a constant force. Returns (q, qd, status).

    The stage states, accelerations and the dynamics' scratch live in two
    arrays allocated once per call (the state is six numbers; temporaries
    would cost more than the arithmetic), and the dynamics are evaluated at
    one place in the code (compiled once, where four calls would compile
    four copies)."""
    S = np.empty((14, 3))
    W = np.empty((N_WORK, 3, 3))
    q, qd = S[0], S[1]
    Q, V, A = S[2:6], S[6:10], S[10:14]  # stage states and accelerations
    for i in range(3):
        q[i] = q0[i]
        qd[i] = qd0[i]
    status = OK
    h = 0.5 * dt
    w = dt / 6.0
    for _ in range(n):
        st = OK
        for s in range(4):
            if s == 0:
                for i in range(3):
                    Q[0, i] = q[i]
                    V[0, i] = qd[i]
            else:
                c = dt if s == 3 else h
                for i in range(3):
                    Q[s, i] = q[i] + c * V[s - 1, i]
                    V[s, i] = qd[i] + c * A[s - 1, i]
            st = max(st, plant_accel_into(rp, coef, Q[s], V[s], f, visc, coul, veps, A[s], W))
        finite = True
        for i in range(3):
            q[i] += w * (V[0, i] + 2.0 * V[1, i] + 2.0 * V[2, i] + V[3, i])
            qd[i] += w * (A[0, i] + 2.0 * A[1, i] + 2.0 * A[2, i] + A[3, i])
            if not (np.isfinite(q[i]) and np.isfinite(qd[i])):
                finite = False
        if st != OK:
            status = st
            break
        if not finite:
            status = SINGULAR
            break
    return q, qd, status


# --------------------------------------------------------------------------- #
# trajectory


@kernel
def joint_ref(rp, p, pd, pdd):
    """(q, qd, qdd, status) from a task-space reference: q = IK(p), qd = J pd,
    qdd = J pdd + h."""
    q, status = ik(rp, p)
    if status != OK:
        nan3 = np.full(3, np.nan)
        return q, nan3, nan3.copy(), status
    J, status = jac(rp, p, q)
    qd = matvec3(J, pd)
    qdd = matvec3(J, pdd) + bias(p, q, pd, qd)
    return q, qd, qdd, status


# --------------------------------------------------------------------------- #
# control laws


@kernel(inline=True)
def ctc_law_into(rp, coef, Kp, Kv, q, qd, qr, qdr, qddr, f, W):
    """Computed torque, eq. (8): f = M (qdd_d + Kv e' + Kp e) + c + G at the
    measured state, into ``f``, with the scratch ``W`` (:data:`N_WORK`);
    returns the status."""
    status = terms_into(rp, coef, q, qd, W)
    e, ed, a = W[5, 0], W[5, 2], W[5, 1]  # pd and the friction slot are free here
    for i in range(3):
        e[i] = qr[i] - q[i]
        ed[i] = qdr[i] - qd[i]
    for i in range(3):
        a[i] = (qddr[i] + (Kv[i, 0] * ed[0] + Kv[i, 1] * ed[1] + Kv[i, 2] * ed[2])
                + (Kp[i, 0] * e[0] + Kp[i, 1] * e[1] + Kp[i, 2] * e[2]))
    M = W[2]
    for i in range(3):
        f[i] = (M[i, 0] * a[0] + M[i, 1] * a[1] + M[i, 2] * a[2]) + W[4, 1, i] + W[4, 2, i]
    return status


@kernel
def ctc_law(rp, coef, Kp, Kv, q, qd, qr, qdr, qddr):
    """Computed torque, eq. (8): f = M (qdd_d + Kv e' + Kp e) + c + G at the
    measured state. Returns (f, status)."""
    f = np.empty(3)
    W = np.empty((N_WORK, 3, 3))
    status = ctc_law_into(rp, coef, Kp, Kv, q, qd, qr, qdr, qddr, f, W)
    return f, status


@kernel(inline=True)
def _pid_sum(Kp, Ki, Kd, e, integ, ed, f):
    for i in range(3):
        f[i] = ((Kp[i, 0] * e[0] + Kp[i, 1] * e[1] + Kp[i, 2] * e[2])
                + (Ki[i, 0] * integ[0] + Ki[i, 1] * integ[1] + Ki[i, 2] * integ[2])
                + (Kd[i, 0] * ed[0] + Kd[i, 1] * ed[1] + Kd[i, 2] * ed[2]))


@kernel(inline=True)
def pid_law_into(Kp, Ki, Kd, fmax, e, ed, integ, dt, f, new):
    """Joint PID f = Kp e + Ki int(e) + Kd e' with conditional-integration
    anti-windup against |f_i| <= fmax_i, into ``f`` and the new integral
    ``new`` (neither may be ``e``, ``ed`` or ``integ``)."""
    for i in range(3):
        new[i] = integ[i] + e[i] * dt
    _pid_sum(Kp, Ki, Kd, e, new, ed, f)
    for i in range(3):
        if f[i] > fmax[i] or f[i] < -fmax[i]:
            # do not integrate the component that drives further into saturation
            if (f[i] > 0.0) == (e[i] > 0.0):
                new[i] = integ[i]
    _pid_sum(Kp, Ki, Kd, e, new, ed, f)


@kernel
def pid_law(Kp, Ki, Kd, fmax, e, ed, integ, dt):
    """:func:`pid_law_into`. Returns (f, new integral)."""
    f = np.empty(3)
    new = np.empty(3)
    pid_law_into(Kp, Ki, Kd, fmax, e, ed, integ, dt, f, new)
    return f, new


@kernel(inline=True)
def saturate_into(f, fmax, out):
    """out = f clipped to +-fmax, NaN kept (out may be f)."""
    for i in range(3):
        if f[i] != f[i]:  # keep NaN visible
            out[i] = f[i]
        else:
            out[i] = min(max(f[i], -fmax[i]), fmax[i])


@kernel(inline=True)
def saturate(f, fmax):
    out = np.empty(3)
    saturate_into(f, fmax, out)
    return out


@kernel(inline=True)
def ctc_command_into(rp, coef, Kp, Kv, fmax, q, qd, qr, qdr, qddr, f, W):
    """:func:`ctc_law` then :func:`saturate` into ``f``, with the scratch
    ``W`` (:data:`N_WORK`); NaN where the measured state has no kinematics
    (so the loop stops visibly)."""
    st = ctc_law_into(rp, coef, Kp, Kv, q, qd, qr, qdr, qddr, f, W)
    if st != OK:
        f[:] = np.nan
    saturate_into(f, fmax, f)


@kernel(inline=True)
def pid_command_into(Kp, Ki, Kd, fmax, q, qd, qr, qdr, integ, dt, f, S):
    """:func:`pid_law_into` on e = qr - q, e' = qdr - qd, then
    :func:`saturate_into`, into ``f``, with the scratch ``S`` (3, 3): e, e'
    and the new integral in its rows (the integral in ``S[2]``)."""
    e, ed, new = S[0], S[1], S[2]
    for i in range(3):
        e[i] = qr[i] - q[i]
        ed[i] = qdr[i] - qd[i]
    pid_law_into(Kp, Ki, Kd, fmax, e, ed, integ, dt, f, new)
    saturate_into(f, fmax, f)


# --------------------------------------------------------------------------- #
# batches along a trajectory

@kernel
def joint_ref_batch(rp, P, PD, PDD):
    """:func:`joint_ref` along a path. Returns (Q, QD, QDD, k_bad) with k_bad
    the first sample without kinematics (-1 if none)."""
    n = P.shape[0]
    Q = np.empty((n, 3))
    QD = np.empty((n, 3))
    QDD = np.empty((n, 3))
    for k in range(n):
        Q[k], QD[k], QDD[k], st = joint_ref(rp, P[k], PD[k], PDD[k])
        if st != OK:
            return Q, QD, QDD, k
    return Q, QD, QDD, -1


# check_path codes
PATH_OK = 0
PATH_NONFINITE = 1
PATH_Z_LIMITS = 2
PATH_UNREACHABLE = 3
PATH_SINGULAR = 4
PATH_FAR = 5          # more than FAR_RODS rod lengths from the origin (units?)
PATH_STROKE = 6       # a carriage beyond its rail's stroke [q_min_i, q_max_i]
PATH_INCLINE = 7      # a universal joint beyond its incline range
PATH_SKEW = 8         # a universal joint beyond its skew range
PATH_ROD_RAIL = 9     # a rod too close to a rail, or a rail between a limb's rods
PATH_PLATFORM_RAIL = 10  # the platform too close to a rail
PATH_RAIL_BETWEEN = 11   # a rail passes between the two rods of a limb

#: A point farther than this many rod lengths from the origin is refused as
#: a probable units mistake.
FAR_RODS = 100.0

# packed indices of the limits (lindelta.params.PACK_FIELDS; tests/test_params.py
# checks them against it): the stroke of rail i is rp[_QMIN + i] .. rp[_QMAX + i]
_QMIN, _QMAX, _IMIN, _IMAX, _SKEW = 17, 20, 23, 24, 25
_A, _C, _D, _W, _RODR, _RAILR = 26, 27, 28, 29, 30, 31


@kernel(inline=True)
def eig3sym(A):
    """Eigenvalues (ascending) of a symmetric 3x3 matrix, in closed form
    (the trigonometric solution of the characteristic cubic)."""
    p1 = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    tr = A[0, 0] + A[1, 1] + A[2, 2]
    out = np.empty(3)
    if p1 == 0.0:
        out[0], out[1], out[2] = A[0, 0], A[1, 1], A[2, 2]
        out.sort()
        return out
    m = tr / 3.0
    d0, d1, d2 = A[0, 0] - m, A[1, 1] - m, A[2, 2] - m
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    # B = (A - m I) / p, r = det(B) / 2
    b00, b11, b22 = d0 / p, d1 / p, d2 / p
    b01, b02, b12 = A[0, 1] / p, A[0, 2] / p, A[1, 2] / p
    detb = (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02))
    r = min(max(0.5 * detb, -1.0), 1.0)
    phi = np.arccos(r) / 3.0
    hi = m + 2.0 * p * np.cos(phi)
    lo = m + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    out[0], out[1], out[2] = lo, tr - hi - lo, hi
    return out


@kernel
def cond_jac(J):
    """2-norm condition number of J from the eigenvalues of J^T J."""
    A = np.empty((3, 3))
    for r in range(3):
        for k in range(r, 3):
            A[r, k] = J[0, r] * J[0, k] + J[1, r] * J[1, k] + J[2, r] * J[2, k]
            A[k, r] = A[r, k]
    ev = eig3sym(A)
    if not ev[0] > 0.0:
        return np.inf
    return np.sqrt(ev[2] / ev[0])


@kernel(inline=True)
def joint_angles(rp, p, q, i):
    """(incline, skew) of limb i's universal joints, rad: incline from the rail
    in the radial plane, positive towards the axis, atan2(-l.e_i, l.e_z);
    skew asin(l.t_i / L), with l = P - R e_i - q_i e_z and t_i = e_z x e_i."""
    ex, ey = rp[2 + 2 * i], rp[3 + 2 * i]
    lx = p[0] - rp[0] * ex
    ly = p[1] - rp[0] * ey
    lz = p[2] - q[i]
    le = lx * ex + ly * ey
    lt = -lx * ey + ly * ex
    s = lt / rp[1]
    s = min(max(s, -1.0), 1.0)
    return np.arctan2(-le, lz), np.arcsin(s)


@kernel(inline=True)
def _seg_dist(px, py, ax, ay, bx, by):
    """Distance in the plane from point (px, py) to the segment a-b."""
    dx, dy = bx - ax, by - ay
    n2 = dx * dx + dy * dy
    u = 0.0
    if n2 > 0.0:
        u = ((px - ax) * dx + (py - ay) * dy) / n2
        u = min(max(u, 0.0), 1.0)
    ex, ey = ax + u * dx - px, ay + u * dy - py
    return np.sqrt(ex * ex + ey * ey)


@kernel(inline=True)
def rail_clearance(rp, p):
    """Clearance of the rods and the platform from the rails (rails taken as
    infinite lines along Z through A_j = a e_j).

    Returns (code, limb, rail, margin): code PATH_OK, PATH_ROD_RAIL,
    PATH_RAIL_BETWEEN or PATH_PLATFORM_RAIL; margin the distance short of the clearance, m (<= 0
    when ok). A rod of limb i must keep rail_radius + rod_radius from every
    rail axis (from its own rail: not closer than it starts at the carriage),
    no rail axis may pass between the two rods of a limb, and the platform
    disc (radius hypot(d, w / 2)) must keep rail_radius from every rail axis.
    """
    a, c, d, w = rp[_A], rp[_C], rp[_D], rp[_W]
    half = 0.5 * w
    clr = rp[_RODR] + rp[_RAILR]
    rplat = np.sqrt(d * d + half * half) + rp[_RAILR]
    for j in range(3):
        axj, ayj = a * rp[2 + 2 * j], a * rp[3 + 2 * j]
        dx, dy = p[0] - axj, p[1] - ayj
        dp = np.sqrt(dx * dx + dy * dy)
        if dp < rplat:
            return PATH_PLATFORM_RAIL, -1, j, rplat - dp
    for i in range(3):
        ex, ey = rp[2 + 2 * i], rp[3 + 2 * i]
        tx, ty = -ey, ex
        s0x, s0y = (a - c) * ex, (a - c) * ey
        e0x, e0y = p[0] + d * ex, p[1] + d * ey
        Dx, Dy = e0x - s0x, e0y - s0y
        for j in range(3):
            axj, ayj = a * rp[2 + 2 * j], a * rp[3 + 2 * j]
            # a rail between the two rods of the limb
            if half > 0.0:
                det = Dx * ty - Dy * tx
                if abs(det) > 1e-15:
                    rx, ry = axj - s0x, ayj - s0y
                    al = (rx * ty - ry * tx) / det
                    be = (Dx * ry - Dy * rx) / det
                    if 0.0 < al < 1.0 and abs(be) < half:
                        return PATH_RAIL_BETWEEN, i, j, half - abs(be)
            for k in range(2):
                sg = -1.0 if k == 0 else 1.0
                sx, sy = s0x + sg * half * tx, s0y + sg * half * ty
                dist = _seg_dist(axj, ayj, sx, sy, e0x + sg * half * tx, e0y + sg * half * ty)
                need = clr
                if j == i:
                    d0 = np.sqrt((axj - sx) ** 2 + (ayj - sy) ** 2)
                    need = min(clr, d0 * (1.0 - 1e-9))
                if dist < need:
                    return PATH_ROD_RAIL, i, j, need - dist
    return PATH_OK, -1, -1, 0.0


@kernel
def check_one(rp, p, cond_max, tol):
    """Every workspace test of one platform position p, in a fixed order.

    Returns (code, i, j, value, cond): ``code`` a PATH_* constant (the first
    test that fails), ``i`` the limb or rail concerned (-1 if none; for
    PATH_STROKE the rail, checked against its own stroke), ``j`` a
    second index (the rail of PATH_ROD_RAIL, the bound 0 lower / 1 upper of
    PATH_STROKE and PATH_INCLINE), ``value`` the offending value (q_i m,
    angle rad, clearance shortfall m) and ``cond`` = cond(J) where known.
    Order: finite, units (FAR_RODS), z limits, reach, stroke, cond(J),
    joint incline and skew, rail clearance. ``rp`` is
    ``RobotParams.packed_workspace`` (the dynamics vector followed by the
    limits).
    """
    if rp.shape[0] < _RAILR + 1:
        raise ValueError("check_one needs RobotParams.packed_workspace (with the limits)")
    if not (np.isfinite(p[0]) and np.isfinite(p[1]) and np.isfinite(p[2])):
        return PATH_NONFINITE, -1, -1, np.nan, np.nan
    far = FAR_RODS * rp[1]
    if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] > far * far:
        return PATH_FAR, -1, -1, np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]), np.nan
    if p[2] < rp[8] - tol or p[2] > rp[9] + tol:
        return PATH_Z_LIMITS, -1, -1, p[2], np.nan
    q, st = ik(rp, p)
    if st != OK:
        for i in range(3):
            if not np.isfinite(q[i]):
                return PATH_UNREACHABLE, i, -1, np.nan, np.inf
    for i in range(3):
        if q[i] < rp[_QMIN + i] - tol:
            return PATH_STROKE, i, 0, q[i], np.nan
        if q[i] > rp[_QMAX + i] + tol:
            return PATH_STROKE, i, 1, q[i], np.nan
    J, st = jac(rp, p, q)
    if st != OK:
        return PATH_SINGULAR, -1, -1, np.nan, np.inf
    cj = cond_jac(J)
    if not cj <= cond_max:
        return PATH_SINGULAR, -1, -1, np.nan, cj
    for i in range(3):
        inc, skew = joint_angles(rp, p, q, i)
        if inc < rp[_IMIN] - tol:
            return PATH_INCLINE, i, 0, inc, cj
        if inc > rp[_IMAX] + tol:
            return PATH_INCLINE, i, 1, inc, cj
        if abs(skew) > rp[_SKEW] + tol:
            return PATH_SKEW, i, -1, skew, cj
    code, i, j, val = rail_clearance(rp, p)
    if code != PATH_OK:
        return code, i, j, val, cj
    return PATH_OK, -1, -1, 0.0, cj


@kernel
def check_path(rp, P, cond_max, tol):
    """First failing sample of a path: returns (k, code, cond), k = -1 if all
    pass. Codes: the PATH_* constants of :func:`check_one`."""
    n = P.shape[0]
    for k in range(n):
        code, i, j, val, cj = check_one(rp, P[k], cond_max, tol)
        if code != PATH_OK:
            return k, code, cj
    return -1, PATH_OK, 0.0  # rp: RobotParams.packed_workspace


@kernel
def classify_points(rp, P, cond_max):
    """:func:`check_one` on every row of P (N, 3): (codes (N,) int64, cond (N,))."""
    n = P.shape[0]
    codes = np.empty(n, dtype=np.int64)
    conds = np.empty(n)
    for k in range(n):
        code, i, j, val, cj = check_one(rp, P[k], cond_max, 1e-12)
        codes[k] = code
        conds[k] = cj
    return codes, conds
