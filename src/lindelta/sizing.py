"""Actuator sizing from a run: what each axis's motor and transmission must give.

:func:`sizing` takes any run (a :class:`lindelta.SimResult`, or anything with
``t`` (N,), ``qd`` (N, 3) and ``f`` (N, 3)) and returns, per axis, the peak
and RMS force, the peak speed, the peak and mean power and the energy
regenerated (flowing back from the carriage into the drive); with a
:class:`Transmission` (a belt pulley or a screw, its efficiency and the
motor's rotor inertia) also the motor torque and speed and the inertia
ratio; with a motor's rated curve, whether every operating point lies under
it. :func:`plot_sizing` draws force against speed per axis. The formulas are
in ``docs/planning.md`` (section "Actuator sizing").

Time weighting: the run's forces are held over each control period (zero-
order hold), so a sample k counts for t[k+1] - t[k]; the last sample (whose
force is never applied) does not count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._util import real_number
from .errors import ParameterError

__all__ = ["Transmission", "sizing", "plot_sizing"]


#: Pulley radii (m) and screw leads (m per revolution) beyond these are
#: taken for values in millimetres.
MAX_PULLEY_RADIUS = 0.5
MAX_LEAD = 0.5


@dataclass(frozen=True)
class Transmission:
    """A rotary motor driving each carriage through a belt or a screw.

    Parameters
    ----------
    kind : "belt" or "screw"
    pulley_radius : float, m (belt): carriage speed v = omega r
    lead : float, m per revolution (screw): v = omega lead / (2 pi)
    efficiency : float in (0, 1]: motor torque tau = f k / eta when the
        motor drives the carriage (f v >= 0), tau = f k eta when the carriage
        drives the motor back, with k = r or lead / (2 pi)
    rotor_inertia : float, kg m^2, motor rotor (plus pulley or screw);
        accelerating it costs J_m omega_dot more torque
    rated_curve : list of (speed rpm, torque N m) or None
        The motor's peak (intermittent) torque against speed, e.g.
        [[0, 1.3], [3000, 1.3], [5000, 0.6]]; linear between the points and
        zero beyond the last speed.
    rated_torque : float, N m, or None: the continuous (RMS) rating
    """

    kind: str = "belt"
    pulley_radius: float | None = None
    lead: float | None = None
    efficiency: float = 1.0
    rotor_inertia: float = 0.0
    rated_curve: tuple | None = None
    rated_torque: float | None = None
    _k: float = field(init=False, repr=False, compare=False, default=0.0)

    def __post_init__(self):
        if self.kind not in ("belt", "screw"):
            raise ParameterError(f"transmission kind must be 'belt' or 'screw', got {self.kind!r}",
                                 keys="kind")
        if self.kind == "belt":
            if self.pulley_radius is None:
                raise ParameterError("a belt transmission needs pulley_radius (m)",
                                     keys="pulley_radius")
            k = real_number("pulley_radius", self.pulley_radius, positive=True, key="pulley_radius")
            if k > MAX_PULLEY_RADIUS:
                raise ParameterError(
                    f"pulley_radius = {k!r} m: a pulley larger than {MAX_PULLEY_RADIUS:g} m looks "
                    f"like a value in millimetres; lindelta reads metres (a 20-tooth GT2 pulley: "
                    f"0.00637 m)", keys="pulley_radius")
        else:
            if self.lead is None:
                raise ParameterError("a screw transmission needs lead (m per revolution)",
                                     keys="lead")
            lead = real_number("lead", self.lead, positive=True, key="lead")
            if lead > MAX_LEAD:
                raise ParameterError(
                    f"lead = {lead!r} m per revolution: a lead beyond {MAX_LEAD:g} m looks like a "
                    f"value in millimetres; lindelta reads metres (a T8 screw: 0.008 m)",
                    keys="lead")
            k = lead / (2.0 * math.pi)
        object.__setattr__(self, "_k", k)
        eta = real_number("efficiency", self.efficiency, positive=True, key="efficiency")
        if eta > 1.0:
            raise ParameterError(f"efficiency must be in (0, 1], got {eta}", keys="efficiency")
        real_number("rotor_inertia", self.rotor_inertia, nonneg=True, key="rotor_inertia")
        if self.rated_curve is not None:
            c = np.asarray(self.rated_curve, dtype=float)
            if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 1 or not np.isfinite(c).all() \
                    or (c < 0).any() or (np.diff(c[:, 0]) <= 0).any():
                raise ParameterError(
                    "rated_curve must be a list of [speed rpm, torque N m] pairs with increasing "
                    f"speeds >= 0 and torques >= 0, got {self.rated_curve!r}", keys="rated_curve")
            object.__setattr__(self, "rated_curve", tuple(map(tuple, c.tolist())))
        if self.rated_torque is not None:
            real_number("rated_torque", self.rated_torque, positive=True, key="rated_torque")

    @property
    def ratio(self) -> float:
        """k, m per rad: v = k omega, and f k = tau (lossless)."""
        return self._k

    def rated_torque_at(self, rpm) -> np.ndarray:
        """Peak torque of the rated curve at |speed| (rpm), N m (0 beyond it)."""
        c = np.asarray(self.rated_curve, dtype=float)
        w = np.abs(np.asarray(rpm, dtype=float))
        if c.shape[0] == 1:
            return np.where(w <= c[0, 0], c[0, 1], 0.0)
        return np.where(w <= c[-1, 0], np.interp(w, c[:, 0], c[:, 1]), 0.0)


def _weights(t: np.ndarray) -> np.ndarray:
    """Hold time of each sample (the last one holds for 0)."""
    w = np.zeros_like(t)
    w[:-1] = np.diff(t)
    return w


def sizing(result, transmission: Transmission | None = None, robot=None) -> dict:
    """Per-axis actuator requirements of a run (JSON-ready dict).

    Parameters
    ----------
    result : SimResult or any object with t (N,) s, qd (N, 3) m/s, f (N, 3) N
        (and q (N, 3) m for the inertia ratio)
    transmission : Transmission or None
    robot : RobotParams or None, for the inertia ratio (the carriage-side
        inertia M_ii(q) of the exact rigid-rod model, reflected to the motor)

    Returns
    -------
    dict with ``axes``: a list of 3 dicts (axis 1..3) with peak_force_N,
    rms_force_N, peak_speed_m_s, peak_power_W, mean_power_W (time average of
    f qd), mean_positive_power_W, regenerated_energy_J (integral of
    max(-f qd, 0)); with a transmission also peak_torque_Nm, rms_torque_Nm,
    peak_speed_rpm, torque_from_rotor_inertia_Nm (peak), and with a robot
    inertia_ratio_max / inertia_ratio_mean; with a rated curve
    within_rated_curve (bool), worst_torque_to_rated (max over samples of
    |tau| / rated(speed)), and with a continuous rating rms_to_rated.
    ``duration_s`` and ``transmission`` describe the input.
    """
    t = np.asarray(result.t, dtype=float)
    qd = np.asarray(result.qd, dtype=float)
    f = np.asarray(result.f, dtype=float)
    if t.ndim != 1 or t.size < 2 or qd.shape != (t.size, 3) or f.shape != (t.size, 3):
        raise ParameterError(f"sizing needs t (N,), qd (N, 3) and f (N, 3) with N >= 2; got "
                             f"{t.shape}, {qd.shape}, {f.shape}")
    ok = np.isfinite(f).all(axis=1) & np.isfinite(qd).all(axis=1)
    w = _weights(t) * ok
    T = float(w.sum())
    if not T > 0:
        raise ParameterError("sizing: the run has no finite samples to size from")
    f0 = np.where(ok[:, None], f, 0.0)
    v0 = np.where(ok[:, None], qd, 0.0)
    P = f0 * v0
    used = w > 0
    qdd = np.gradient(v0, t, axis=0)
    if transmission is not None and robot is not None and getattr(result, "q", None) is not None:
        from .dynamics import RigidRodModel

        model = RigidRodModel(robot)
        q = np.asarray(result.q, dtype=float)
        step = max(1, t.size // 400)
        Mii = np.array([np.diag(model.mass_matrix(q[k])) for k in range(0, t.size, step)
                        if np.isfinite(q[k]).all()])
    else:
        Mii = None
    axes = []
    for i in range(3):
        d = {
            "peak_force_N": float(np.abs(f0[used, i]).max()),
            "rms_force_N": float(math.sqrt((w * f0[:, i] ** 2).sum() / T)),
            "peak_speed_m_s": float(np.abs(v0[used, i]).max()),
            "peak_power_W": float(P[used, i].max()),
            "mean_power_W": float((w * P[:, i]).sum() / T),
            "mean_positive_power_W": float((w * np.maximum(P[:, i], 0.0)).sum() / T),
            "regenerated_energy_J": float((w * np.maximum(-P[:, i], 0.0)).sum()),
        }
        if transmission is not None:
            tr = transmission
            k, eta = tr.ratio, tr.efficiency
            omega = v0[:, i] / k
            alpha = qdd[:, i] / k
            tau_load = np.where(P[:, i] >= 0.0, f0[:, i] * k / eta, f0[:, i] * k * eta)
            tau = tau_load + tr.rotor_inertia * alpha
            rpm = omega * 60.0 / (2.0 * math.pi)
            d.update({
                "peak_torque_Nm": float(np.abs(tau[used]).max()),
                "rms_torque_Nm": float(math.sqrt((w * tau ** 2).sum() / T)),
                "peak_speed_rpm": float(np.abs(rpm[used]).max()),
                "torque_from_rotor_inertia_Nm": float(np.abs(tr.rotor_inertia * alpha[used]).max()),
            })
            if Mii is not None and tr.rotor_inertia > 0:
                J_load = Mii[:, i] * k ** 2
                d["inertia_ratio_max"] = float(J_load.max() / tr.rotor_inertia)
                d["inertia_ratio_mean"] = float(J_load.mean() / tr.rotor_inertia)
            if tr.rated_curve is not None:
                rated = tr.rated_torque_at(rpm[used])
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(rated > 0, np.abs(tau[used]) / rated,
                                     np.where(np.abs(tau[used]) > 0, np.inf, 0.0))
                d["worst_torque_to_rated"] = float(ratio.max())
                d["within_rated_curve"] = bool(ratio.max() <= 1.0)
            if tr.rated_torque is not None:
                d["rms_to_rated"] = float(d["rms_torque_Nm"] / tr.rated_torque)
        axes.append(d)
    out = {"duration_s": T, "axes": axes,
           "transmission": None if transmission is None else {
               "kind": transmission.kind, "pulley_radius_m": transmission.pulley_radius,
               "lead_m": transmission.lead, "efficiency": transmission.efficiency,
               "rotor_inertia_kg_m2": transmission.rotor_inertia,
               "rated_curve_rpm_Nm": None if transmission.rated_curve is None else
               [list(p) for p in transmission.rated_curve],
               "rated_torque_Nm": transmission.rated_torque}}
    return out


def verdict(size: dict) -> str | None:
    """One line saying whether the motor of a :func:`sizing` result is
    enough: its peak torque against the rated curve (rotor inertia included),
    its RMS torque against the continuous rating and the largest inertia
    ratio; None when the transmission gives no rating to judge by."""
    axes = size.get("axes") or []

    def worst(key):
        """(axis, value) of the largest ``key`` over the axes, or None."""
        vals = [(a.get(key), i) for i, a in enumerate(axes) if a.get(key) is not None]
        return None if not vals else max(vals)[::-1]

    parts, ok = [], True
    peak, rms = worst("worst_torque_to_rated"), worst("rms_to_rated")
    if peak is not None:
        ok &= peak[1] <= 1.0
        parts.append(f"peak torque {peak[1]:.2f} of the rated curve (axis {peak[0] + 1}, rotor "
                     f"inertia included): {'within' if peak[1] <= 1.0 else 'OUTSIDE'} it")
    if rms is not None:
        ok &= rms[1] <= 1.0
        parts.append(f"RMS torque {rms[1]:.2f} of the continuous rating (axis {rms[0] + 1})"
                     + ("" if rms[1] <= 1.0 else ": OVER it"))
    if not parts:
        return None
    ratio = [a.get("inertia_ratio_max") for a in axes if a.get("inertia_ratio_max") is not None]
    if ratio:
        parts.append(f"load-to-rotor inertia ratio up to {max(ratio):.1f}")
    return ("motor: " + ("enough" if ok else "NOT enough") + " for this motion; "
            + "; ".join(parts))


def plot_sizing(result, path, transmission: Transmission | None = None, title: str = ""):
    """Force against speed per axis (the run's operating points), with the
    motor's rated curve mapped to the carriage (f = tau eta / k, v = k
    omega) where the transmission gives one. Writes a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import atomic_savefig

    qd = np.asarray(result.qd, dtype=float)[:-1]
    f = np.asarray(result.f, dtype=float)[:-1]
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.4), sharey=True, constrained_layout=True)
    for i, ax in enumerate(axs):
        ax.plot(qd[:, i], f[:, i], ".", ms=2, color=f"C{i}", label="operating points")
        if transmission is not None and transmission.rated_curve is not None:
            c = np.asarray(transmission.rated_curve, dtype=float)
            k, eta = transmission.ratio, transmission.efficiency
            v = np.concatenate([c[:, 0], [c[-1, 0]]]) * 2 * math.pi / 60.0 * k
            fr = np.concatenate([c[:, 1], [0.0]]) * eta / k
            for sv, sf in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
                ax.plot(sv * v, sf * fr, "k-", lw=1.2,
                        label="motor's rated curve" if (sv, sf) == (1, 1) else None)
        ax.axhline(0, color="0.7", lw=0.5)
        ax.axvline(0, color="0.7", lw=0.5)
        ax.set_xlabel(f"carriage speed qd_{i + 1} (m/s)")
        ax.set_title(f"axis {i + 1}: peak {np.abs(f[:, i]).max():.3g} N, "
                     f"{np.abs(qd[:, i]).max():.3g} m/s", fontsize=10)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("actuator force f (N)")
    axs[0].legend(fontsize=8, loc="best")
    fig.suptitle(title or "Actuator force against speed")
    out = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return out
