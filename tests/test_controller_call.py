"""Controller.__call__ from Python: the lean path for float64 (3,) arrays and
the checked path for anything else give the same force and advance the state
once; bad input is refused by name in one line; a law's non-zero status
gives NaN forces."""

from __future__ import annotations

import numpy as np
import pytest

import lindelta as ld
from lindelta.errors import ParameterError
from lindelta.schema import Schema

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)


def inputs(robot):
    q = ld.kinematics.inverse(robot, np.array([0.01, -0.01, 0.35]))
    qd = np.array([0.01, -0.02, 0.03])
    ref = ld.JointReference(q + 2e-3, qd * 0.9, np.array([0.1, 0.2, -0.1]))
    return q, qd, ref


def make(name, robot):
    return {"adrc": lambda: ld.ADRC(30.0, 150.0, 1.0, ld.MassSplitModel(robot)),
            "task-ctc": lambda: ld.TaskSpaceCTC(ld.MassSplitModel(robot), 900.0, 60.0),
            "pid": lambda: ld.PID(2500.0, 200.0, 350.0)}[name]()


@pytest.mark.parametrize("name", ["adrc", "task-ctc", "pid"])
def test_other_array_kinds_give_the_fast_paths_force_and_state(name):
    robot = PRINTER
    q, qd, ref = inputs(robot)
    kinds = {
        "lists": lambda x: [float(v) for v in x],
        "float32": lambda x: x.astype(np.float32),
        "strided": lambda x: np.repeat(x, 2)[::2],
    }
    a = make(name, robot)
    fa = [a(0.001 * k, q, qd, ref) for k in range(3)]
    for kind, conv in kinds.items():
        b = make(name, robot)
        args = [conv(x) for x in (q, qd, *ref)]
        fb = [b(0.001 * k, args[0], args[1], tuple(args[2:])) for k in range(3)]
        if kind == "float32":   # the same as the fast path on the float32 values
            c = make(name, robot)
            r = [np.asarray(x, np.float64) for x in args]
            fc = [c(0.001 * k, r[0], r[1], tuple(r[2:])) for k in range(3)]
            np.testing.assert_array_equal(np.array(fb), np.array(fc))
            np.testing.assert_array_equal(b.state, c.state)
        else:
            np.testing.assert_array_equal(np.array(fb), np.array(fa), err_msg=kind)
            np.testing.assert_array_equal(b.state, a.state, err_msg=kind)
    # an integer time is a time
    np.testing.assert_array_equal(make(name, robot)(0, q, qd, ref), fa[0])
    assert np.isfinite(np.array(fa)).all() and np.abs(np.array(fa)).max() > 0.1


@pytest.mark.parametrize("call, words", [
    (lambda c, q, qd, r: c(0.0, q[:2], qd, r), "q must be 3 numbers, got an array of shape (2,)"),
    (lambda c, q, qd, r: c(0.0, q, [1.0, 2.0, 3.0, 4.0], r),
     "qd must be 3 numbers, got [1.0, 2.0, 3.0, 4.0] (shape (4,))"),
    (lambda c, q, qd, r: c(0.0, q.reshape(1, 3), qd, r),
     "q must be 3 numbers, got an array of shape (1, 3)"),
    (lambda c, q, qd, r: c(0.0, q, qd, (r.q, r.qd)), "ref must be (q, qd, qdd)"),
    (lambda c, q, qd, r: c(0.0, q, qd, (r.q, r.qd, np.zeros((3, 1)))),
     "ref.qdd must be 3 numbers, got an array of shape (3, 1)"),
    (lambda c, q, qd, r: c("soon", q, qd, r), "t must be a number (s), got 'soon'"),
    (lambda c, q, qd, r: c(0.0, "abc", qd, r), "q must be 3 numbers, got 'abc'"),
    (lambda c, q, qd, r: c(0.0, q, qd, 5), "ref must be (q, qd, qdd)"),
])
def test_bad_input_is_refused_by_name(call, words):
    c = make("adrc", PRINTER)
    q, qd, ref = inputs(PRINTER)
    before = c.state.copy()
    with pytest.raises(ParameterError) as err:
        call(c, q, qd, ref)
    msg = str(err.value)
    assert words in msg and "\n" not in msg, msg
    np.testing.assert_array_equal(c.state, before)     # the law did not run


@ld.law
def stop_after_1s(t, q, qd, qr, qdr, qddr, params, state, f):
    for i in range(3):
        f[i] = params[0] * (qr[i] - q[i])
    if t > 1.0:
        return 17
    return 0


class StopAfter1s(ld.Controller):
    schema = Schema()
    law = stop_after_1s

    def pack(self):
        return np.array([100.0])


def test_a_nonzero_status_gives_nan_on_both_paths():
    c = StopAfter1s()
    q, qd, ref = inputs(PRINTER)
    np.testing.assert_allclose(c(0.5, q, qd, ref), 100.0 * (ref.q - q), rtol=1e-15)
    assert np.isnan(c(1.5, q, qd, ref)).all()
    assert np.isnan(c(1.5, list(q), qd, ref)).all()
    assert not np.isnan(c(0.5, list(q), qd, ref)).any()
