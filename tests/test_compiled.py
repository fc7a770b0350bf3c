"""The numba-compiled kernels equal the same source run as plain Python.

The kernels of :mod:`lindelta._kernels` are compiled unless LINDELTA_NO_JIT=1.
A subprocess with that variable evaluates them at fixed inputs and prints the
results as JSON (floats round-trip exactly); this process evaluates the
compiled ones. Agreement to 1e-12 (relative to max(1, |x|)).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import lindelta._jit as jit

SCRIPT = r'''
import numpy as np
import lindelta._jit as jit
from lindelta import _kernels as K
from lindelta import RobotParams, MassSplitModel, RigidRodModel


def results():
    robot = RobotParams.paper().replace(gravity=(1.3, -9.81, 2.2), m_load=0.05)
    rp = robot.packed
    ms = np.ascontiguousarray(MassSplitModel(robot, 0.4).coef)
    rr = np.ascontiguousarray(RigidRodModel(robot).coef)
    p = np.array([0.031, -0.047, 0.52])
    pd = np.array([0.21, -0.13, 0.08])
    pdd = np.array([-1.1, 0.7, 0.4])
    out = {"jit": bool(jit.JIT_ENABLED)}
    q, st = K.ik(rp, p)
    out["ik"] = q.tolist() + [st]
    pf, st = K.fk(rp, q + np.array([0.003, -0.002, 0.001]))
    out["fk"] = pf.tolist() + [st]
    J, st = K.jac(rp, p, q)
    out["jac"] = J.ravel().tolist() + [st]
    qd = J @ pd
    for name, coef in (("ms", ms), ("rr", rr)):
        M, c, G, pp, ppd, st = K.terms(rp, coef, q, qd)
        out["terms_" + name] = (M.ravel().tolist() + c.tolist() + G.tolist() + pp.tolist()
                                + ppd.tolist() + [st])
    qr, qdr, qddr, st = K.joint_ref(rp, p, pd, pdd)
    out["joint_ref"] = qr.tolist() + qdr.tolist() + qddr.tolist() + [st]
    Kp = np.array([[1500.0, 80.0, -20.0], [80.0, 1400.0, 35.0], [-20.0, 35.0, 1600.0]])
    Kv = np.array([[200.0, -5.0, 3.0], [-5.0, 180.0, 7.0], [3.0, 7.0, 220.0]])
    f, st = K.ctc_law(rp, rr, Kp, Kv, q + 0.002, qd - 0.01, qr, qdr, qddr)
    out["ctc_law"] = f.tolist() + [st]
    Ki = np.diag([200.0, 150.0, 250.0])
    Kd = np.diag([350.0, 300.0, 400.0])
    integ = np.array([1e-4, -2e-4, 3e-5])
    e = np.array([0.004, -0.003, 0.0001])
    ed = np.array([0.02, -0.05, 0.01])
    for name, fmax in (("free", np.full(3, np.inf)), ("saturated", np.array([5.0, 5.0, 5.0]))):
        f, new = K.pid_law(Kp, Ki, Kd, fmax, e, ed, integ, 1e-3)
        out["pid_law_" + name] = f.tolist() + new.tolist()
    visc = np.array([0.5, 0.0, 1.0])
    coul = np.array([0.2, 0.3, 0.0])
    for name, coef in (("ms", ms), ("rr", rr)):
        qn, qdn, st = K.rk4_steps(rp, coef, q, qd, np.array([1.0, -2.0, 3.0]), 1e-3, 50,
                                  visc, coul, 1e-3)
        out["rk4_" + name] = qn.tolist() + qdn.tolist() + [st]
    out["energy"] = [float(K.energy(rp, rr, q, qd))]
    return out
'''


def _python_results():
    env = dict(os.environ, LINDELTA_NO_JIT="1")
    code = SCRIPT + "\nimport json\nprint(json.dumps(results()))\n"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_compiled_kernels_equal_python_reference():
    assert jit.JIT_ENABLED, "this process must run the compiled kernels"
    ns = {}
    exec(SCRIPT, ns)
    compiled = ns["results"]()
    reference = _python_results()
    assert compiled.pop("jit") is True and reference.pop("jit") is False
    assert compiled.keys() == reference.keys()
    for key in compiled:
        a, b = np.array(compiled[key], dtype=float), np.array(reference[key], dtype=float)
        assert a.shape == b.shape, key
        assert np.all(np.isfinite(a)), key
        err = np.abs(a - b) / np.maximum(1.0, np.abs(b))
        assert err.max() <= 1e-12, (key, err.max())
    # the saturated PID really saturated (its integral froze in component 1),
    # and the rk4 runs really moved
    assert compiled["pid_law_saturated"][3] == 1e-4
    assert compiled["rk4_rr"][:3] != compiled["ik"][:3]


def test_cached_machine_code_is_dropped_when_any_source_changes(tmp_path):
    """numba keys a cache on the function's own file only; lindelta's guard
    drops the package's cached code when any of its sources changed."""
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    cached = [pkg / "__pycache__" / "a.f-3.py311.nbi", pkg / "sub" / "__pycache__" / "b.g-1.py311.nbc"]
    for c in cached:
        c.write_bytes(b"machine code")
    keep = pkg / "__pycache__" / "a.cpython-311.pyc"
    keep.write_bytes(b"bytecode")

    assert jit.guard_cache(pkg) is True  # no stamp yet: whatever is cached is of unknown sources
    assert not any(c.exists() for c in cached) and keep.exists()
    for c in cached:
        c.write_bytes(b"machine code")
    assert jit.guard_cache(pkg) is False  # sources unchanged: the cache stays
    assert all(c.exists() for c in cached)

    st = (pkg / "sub" / "b.py").stat()
    os.utime(pkg / "sub" / "b.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert jit.guard_cache(pkg) is True  # one file elsewhere in the package was edited
    assert not any(c.exists() for c in cached) and keep.exists()
    assert (pkg / "__pycache__" / jit.CACHE_STAMP).read_text() == jit.sources_stamp(pkg)
