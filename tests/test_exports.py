"""Every built-in controller is importable as ``lindelta.<Class>``, listed in
``__all__``, and the config path (``make_controller(name, values, robot)``)
builds the same controller as the class called directly from Python: the
same class, the same packed parameters and the same force on one call."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta.controllers import CONTROLLERS, make_controller

PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)

#: name -> (config values, the same controller from the Python API)
SAME = {
    "ctc": ({"kp": 900.0, "kv": 60.0},
            lambda r: ld.ComputedTorque(ld.MassSplitModel(r, w=0.5), kp=900.0, kv=60.0)),
    "pid": ({"kp": 2500.0, "ki": 200.0, "kd": 350.0, "force_limit": 40.0},
            lambda r: ld.PID(2500.0, 200.0, 350.0, force_limit=40.0)),
    "pd-gravity": ({"model": "rigid-rod", "omega_n": 30.0, "zeta": 1.0},
                   lambda r: ld.PDGravity(ld.RigidRodModel(r), omega_n=30.0, zeta=1.0)),
    "pd-feedforward": ({"kp": [800.0, 900.0, 1000.0], "kv": 70.0},
                       lambda r: ld.PDFeedforward(ld.MassSplitModel(r), kp=[800.0, 900.0, 1000.0],
                                                  kv=70.0)),
    "task-ctc": ({"omega_n": 35.0, "zeta": 0.9, "w": 0.4},
                 lambda r: ld.TaskSpaceCTC(ld.MassSplitModel(r, w=0.4), omega_n=35.0, zeta=0.9)),
    "sliding-mode": ({"k": 40.0, "kp": 8000.0, "kv": 420.0},
                     lambda r: ld.SlidingMode(ld.MassSplitModel(r), 40.0, kp=8000.0, kv=420.0)),
    "adrc": ({"omega_c": 38.0, "omega_o": 190.0},
             lambda r: ld.ADRC(38.0, 190.0, 1.0, ld.MassSplitModel(r))),
    "eso-pd": ({"kp": 1500.0, "kv": 200.0, "omega_o": 210.0},
               lambda r: ld.ESOPDPlus(ld.MassSplitModel(r), 1500.0, 200.0, 210.0)),
    "adaptive": ({"kd": 150.0, "lam": 15.0},
                 lambda r: ld.AdaptiveComputedTorque(r, kd=150.0, lam=15.0)),
}


def builtin_names():
    return [n for n, c in CONTROLLERS.items() if c.__module__.startswith("lindelta.")]


def test_every_builtin_controller_is_exported_at_top_level():
    names = builtin_names()
    assert len(names) >= 9          # ctc, pid and issue 9's and 10's seven
    for name in names:
        cls = CONTROLLERS[name]
        assert getattr(ld, cls.__name__, None) is cls, f"lindelta.{cls.__name__} ({name!r})"
        assert cls.__name__ in ld.__all__, cls.__name__
    # this test knows every built-in (a new one must be added to SAME)
    assert set(names) == set(SAME)


@pytest.mark.parametrize("robot", [ld.RobotParams.paper(), PRINTER], ids=["paper", "printer"])
@pytest.mark.parametrize("name", sorted(SAME))
def test_make_controller_and_the_class_agree(name, robot):
    values, direct = SAME[name]
    a = make_controller(name, values, robot)
    b = direct(robot)
    assert type(a) is type(b) is CONTROLLERS[name]
    assert a.name == name
    np.testing.assert_array_equal(a.params, b.params)
    np.testing.assert_array_equal(a.state, b.state)
    # one call at a pose 4 mm off the reference, moving: the same force, and a real one
    p = np.array([0.01, 0.005, 0.5 * (robot.z_min + robot.z_max)])
    q = ld.kinematics.inverse(robot, p)
    ref = ld.JointReference(ld.kinematics.inverse(robot, p + [0.004, 0.0, 0.0]),
                            np.array([0.01, -0.02, 0.015]), np.array([0.3, 0.1, -0.2]))
    qd = np.array([0.02, 0.0, -0.01])
    fa, fb = a(0.0, q, qd, ref), b(0.0, q, qd, ref)
    assert np.isfinite(fa).all() and np.abs(fa).max() > 1e-3
    np.testing.assert_array_equal(fa, fb)


def test_readme_shows_a_new_controller_in_use(capsys):
    """The README's controller example runs as written (after the first
    example, which defines ``robot``, the paper's), and the ADRC it shows holds
    the set point with zero error under gravity, from 10 mm off."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", readme, flags=re.S)
              if "ld.ADRC(" in b]
    assert len(blocks) == 1
    ns: dict = {"ld": ld, "robot": ld.RobotParams.paper()}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    res = ns["res"]
    assert res.complete
    err = np.linalg.norm(res.p_ref - res.p, axis=1)
    assert err[0] > 5e-3                     # it started 10 mm off
    assert err[-1] < 1e-9
    assert "about 1e-16 m" in blocks[0] and err[-1] < 1e-14
