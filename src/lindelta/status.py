"""Status codes of a closed-loop run, and the one table of their messages.

Control laws, plant steps and the loop return these integers from compiled
code; :func:`message` turns a code into the sentence a user reads. A plant
or controller module never defines codes of its own: it picks one of these
and, where a number belongs in the message (a gap, a limit), passes it in
``info``.
"""

from __future__ import annotations

OK = 0
NAN_FORCE = 1        #: the controller returned a non-finite force
DIVERGED = 2         #: the plant's state is non-finite or has no kinematics
CONSTRAINT_GAP = 3   #: multibody rod-end gap beyond its bound (info: gap, bound)
TILT = 4             #: platform tilt beyond its bound (info: tilt, bound)
BAD_CTRL = 5         #: the engine refused the actuator force
LAW_FAILED = 6       #: the control law reported a failure of its own (info: its code)
JOINT_LIMIT = 7      #: a joint of the plant reached its range (info: joint index)
WORKSPACE = 8        #: the platform left the workspace (info: z, z_min, z_max)
TRACKING = 9         #: the tracking error exceeded the run's bound (info: error, bound)
ENGINE_UNSTABLE = 10  #: the engine found a non-finite or huge acceleration
BAD_SHAPE = 11       #: a Python controller returned something other than 3 numbers
INTERRUPTED = 12     #: the user interrupted the run (Ctrl-C)
STROKE = 13          #: a slider left its rail stroke (info: rail, q, q_min, q_max)

_JOINTS = ("slider 1", "slider 2", "slider 3")


def _joint_name(i: float) -> str:
    i = int(i)
    if 0 <= i < 3:
        return _JOINTS[i]
    rod = (i - 3) // 2
    return f"universal joint of rod {rod // 2 + 1}{'ab'[rod % 2]} (hinge {(i - 3) % 2 + 1})"


#: code -> (short name, message template). ``{t}`` is the time of the sample
#: that stopped the run; ``{i0}``, ``{i1}``... are the entries of ``info``.
TABLE = {
    NAN_FORCE: ("nan-force", "the controller returned a non-finite force at t = {t} s "
                             "(f = {f})"),
    DIVERGED: ("diverged", "the plant diverged at t = {t} s: its state is non-finite or has "
                           "no forward kinematics (the platform left the reachable space)"),
    CONSTRAINT_GAP: ("constraint-gap", "the constraint residual (rod-end gap) {i0:.6g} m "
                                       "exceeds the bound {i1:.6g} m at t = {t} s: the "
                                       "multibody model is no longer a closed mechanism"),
    TILT: ("tilt", "the platform tilt {i0:.6g} rad exceeds the bound {i1:.6g} rad at t = {t} s"),
    BAD_CTRL: ("bad-ctrl", "the engine refused the actuator force at t = {t} s (f = {f}; "
                           "non-finite or beyond 1e10 N)"),
    LAW_FAILED: ("law-failed", "the control law reported failure code {i0:.0f} at t = {t} s"),
    JOINT_LIMIT: ("joint-limit", "the {joint} reached its range at t = {t} s (the plant's joint "
                                 "limit is active, so the robot is no longer the modelled one)"),
    WORKSPACE: ("workspace", "the platform left the workspace at t = {t} s: z = {i0:.6g} m "
                             "outside [{i1:.6g}, {i2:.6g}] m"),
    TRACKING: ("tracking", "the tracking error {i0:.6g} m exceeds the run's bound {i1:.6g} m at "
                           "t = {t} s (simulation.max_tracking_error)"),
    ENGINE_UNSTABLE: ("engine-unstable", "the physics engine found a non-finite or huge "
                                         "acceleration or force between t = {t0} s and t = {t} s "
                                         "and reset its state"),
    BAD_SHAPE: ("bad-shape", "the controller returned {got} at t = {t} s; a controller must "
                             "return 3 finite forces (N)"),
    INTERRUPTED: ("interrupted", "interrupted at t = {t} s"),
    STROKE: ("stroke", "slider {i0:.0f} left its stroke at t = {t} s: q = {i1:.6g} m outside "
                       "[{i2:.6g}, {i3:.6g}] m"),
}


def name(code: int) -> str:
    """Short name of a status code ("ok" for OK)."""
    return "ok" if code == OK else TABLE[int(code)][0]


def message(code: int, t: float, info=(), **fields) -> str:
    """The user's sentence for ``code`` at time ``t`` (s), ending in "; run
    stopped" (except for OK, which gives "")."""
    if code == OK:
        return ""
    info = [float(v) for v in info]
    vals = {f"i{k}": v for k, v in enumerate(info)}
    vals.update({f"i{k}": float("nan") for k in range(len(info), 6)})
    vals.setdefault("joint", _joint_name(info[0]) if info else "joint")
    vals.update(fields)
    vals["t"] = f"{float(t):.6g}"
    vals.setdefault("f", "nan")
    vals.setdefault("got", "something else")
    vals.setdefault("t0", vals["t"])
    if "joint" in fields:
        vals["joint"] = fields["joint"]
    return TABLE[int(code)][1].format(**vals) + "; run stopped"
