"""Gains from physical quantities, shared by the model-based controllers.

A model-based controller whose closed loop (on a plant equal to its model)
is the linear error system ``e'' + Kv e' + Kp e = 0`` may be given either
(Kp, Kv) or a natural frequency and damping ratio (omega_n, zeta):

    Kp = omega_n^2,   Kv = 2 zeta omega_n,   zeta = Kv / (2 sqrt(Kp))

Both pairs are optional in the schema; :func:`resolve` insists on exactly
one complete pair, and refuses a negative damping ratio (the error system
would then grow like exp(|zeta| omega_n t)). ``docs/controllers.md`` has
the tuning guide.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..schema import Field, gain, optional, real, scalar_or_vec3

def fields(kp_unit: str = "1/s^2", kv_unit: str = "1/s", matrix: bool = True) -> dict:
    """The four optional gain fields kp, kv, omega_n, zeta."""
    g = gain() if matrix else scalar_or_vec3(positive=True)
    return {
        "kp": Field(optional(g), None, kp_unit,
                    "proportional gain Kp (or give omega_n and zeta instead)"),
        "kv": Field(optional(g), None, kv_unit,
                    "derivative gain Kv (or give omega_n and zeta instead)"),
        "omega_n": Field(optional(scalar_or_vec3(positive=True)), None, "rad/s",
                         "natural frequency of the error system: Kp = omega_n^2"),
        "zeta": Field(optional(scalar_or_vec3()), None, "",
                      "damping ratio of the error system: Kv = 2 zeta omega_n (>= 0)"),
    }


def _given(values: dict, given, k) -> bool:
    return values.get(k) is not None and (given is None or k in given)


def check_pair(values: dict, given=None) -> None:
    """Exactly one of (kp, kv) and (omega_n, zeta), each complete; zeta >= 0.

    Raises ParameterError naming the key (``keys``) and the reason.
    """
    has = {k: _given(values, given, k) for k in ("kp", "kv", "omega_n", "zeta")}
    gains, phys = has["kp"] or has["kv"], has["omega_n"] or has["zeta"]
    if gains and phys:
        k = "omega_n" if has["omega_n"] else "zeta"
        reason = ("give either kp and kv, or omega_n and zeta, not both (they set the same "
                  "gains: Kp = omega_n^2, Kv = 2 zeta omega_n)")
        raise ParameterError(f"{k}: {reason}", keys=k, reason=reason)
    if not gains and not phys:
        reason = ("missing required key (number, list of 3 or 3x3 list); requires: kp, kv "
                  "(or omega_n, zeta)")
        raise ParameterError(f"kp: {reason}", keys="kp", reason=reason)
    pair = ("kp", "kv") if gains else ("omega_n", "zeta")
    for k in pair:
        if not has[k]:
            other = pair[1] if k == pair[0] else pair[0]
            reason = (f"missing required key: {other} is given, so {k} is needed too; "
                      f"requires: {', '.join(pair)}")
            raise ParameterError(f"{k}: {reason}", keys=k, reason=reason)
    if phys:
        z = np.asarray(values["zeta"], dtype=float)
        if (z < 0).any():
            reason = (f"must be >= 0, got {values['zeta']}: a negative damping ratio makes the "
                      f"error system e'' + 2 zeta omega_n e' + omega_n^2 e = 0 unstable (its "
                      f"error grows like exp(|zeta| omega_n t))")
            raise ParameterError(f"zeta {reason}", keys="zeta", reason=reason)


def to_kp_kv(kp=None, kv=None, omega_n=None, zeta=None):
    """(Kp, Kv) as given, or from (omega_n, zeta): Kp = wn^2, Kv = 2 zeta wn.

    Returns numbers, 3-lists or 3x3 lists (the gain checks take them all).
    omega_n and zeta are checked by the caller's schema fields (those of
    :func:`fields`) before.
    """
    check_pair({"kp": kp, "kv": kv, "omega_n": omega_n, "zeta": zeta})
    if kp is not None:
        return kp, kv
    wn = np.asarray(omega_n, dtype=float)
    z = np.asarray(zeta, dtype=float)
    kp_, kv_ = wn ** 2, 2.0 * z * wn
    if (kv_ <= 0).any():
        reason = ("zeta = 0 gives Kv = 0: an undamped error system that oscillates for ever; "
                  "give zeta > 0")
        raise ParameterError(f"zeta {reason}", keys="zeta", reason=reason)
    return kp_.tolist(), kv_.tolist()


def damping(kp, kv) -> np.ndarray:
    """(omega_n, zeta) of diagonal gains: omega_n = sqrt(Kp), zeta = Kv / (2 sqrt(Kp))."""
    kp = np.diag(np.atleast_2d(kp)) if np.ndim(kp) == 2 else np.broadcast_to(kp, (3,))
    kv = np.diag(np.atleast_2d(kv)) if np.ndim(kv) == 2 else np.broadcast_to(kv, (3,))
    wn = np.sqrt(np.asarray(kp, float))
    return wn, np.asarray(kv, float) / (2.0 * wn)


# --------------------------------------------------------------------------- #
# the controller's own model, shared by the model-based controllers

def model_fields() -> dict:
    from ..schema import choice
    return {
        "model": Field(choice("mass-split", "rigid-rod"), "mass-split", "",
                       "the controller's own dynamic model"),
        "w": Field(real(lo=0.0, hi=1.0), 0.5, "", "mass proportion ratio of the mass-split "
                                                  "model (only with model = 'mass-split')"),
    }


def check_model(values: dict, given) -> dict:
    """w belongs to the mass-split model only (as for ``ctc``)."""
    if values.get("model") == "rigid-rod":
        if "w" in given and values.get("w") is not None:
            reason = "applies only to model = 'mass-split' (the rigid-rod model has no mass split)"
            raise ParameterError(f"w {reason}", keys="w", reason=reason)
        values = {k: v for k, v in values.items() if k != "w"}
    return values


def given_keys(values: dict, given) -> set:
    """Keys given with a value (None stands for omitted)."""
    return {k for k in (given if given is not None else values) if values.get(k) is not None}


def design_point(robot) -> np.ndarray:
    """q at the workspace's centre (0, 0, (z_min + z_max) / 2), m (3,)."""
    from ..kinematics import inverse
    return inverse(robot, np.array([0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)]))


def force_gains(model, kp=None, kv=None, omega_n=None, zeta=None):
    """Force gains (N/m, N s/m) as given, or from (omega_n, zeta) through the
    model's mass matrix M0 at the design point (the workspace's centre):

        Kp = W M0 W,  Kv = 2 Z^(1/2) W^(1/2) M0 W^(1/2) Z^(1/2),
        W = diag(omega_n), Z = diag(zeta)

    so that the error system linearised there, M0 e'' + Kv e' + Kp e = 0, is
    e'' + 2 zeta omega_n e' + omega_n^2 e = 0 for scalar omega_n and zeta.
    """
    if kp is not None or kv is not None:
        check_pair({"kp": kp, "kv": kv, "omega_n": omega_n, "zeta": zeta})
        return kp, kv
    kpa, kva = to_kp_kv(None, None, omega_n, zeta)
    M0 = model.mass_matrix(design_point(model.robot))
    W = np.diag(np.broadcast_to(np.asarray(omega_n, float), (3,)))
    Zh = np.diag(np.sqrt(np.broadcast_to(np.asarray(zeta, float), (3,))))
    Kp = W @ M0 @ W
    Kv = 2.0 * Zh @ np.sqrt(W) @ M0 @ np.sqrt(W) @ Zh
    return 0.5 * (Kp + Kp.T), 0.5 * (Kv + Kv.T)


class ModelGainsConfig:
    """Config hooks shared by controllers built as ``cls(model, kp, kv,
    force_limit, omega_n=..., zeta=...)`` with the model keys of
    :func:`model_fields`: the model/w check, the kp/kv or omega_n/zeta pair,
    and construction from resolved values."""

    @classmethod
    def check_config(cls, values, given):
        values = check_model(values, given)
        check_pair(values, given_keys(values, given))
        return values

    @classmethod
    def from_config(cls, values, robot, model_robot):
        from ..dynamics import make_model
        model = make_model(values["model"], model_robot, values.get("w", 0.5))
        return cls.from_checked(model, values.get("kp"), values.get("kv"), values["force_limit"],
                                omega_n=values.get("omega_n"), zeta=values.get("zeta"))
