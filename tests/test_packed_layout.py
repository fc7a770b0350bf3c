"""Packed parameter vectors are declared once (lindelta._util.Layout): the
offsets the compiled laws and plant kernels index with, and the vectors
pack() builds, come from the same field list."""

import importlib

import numpy as np
import pytest

import lindelta as ld
from lindelta._util import Layout


def test_layout_bounds_and_pack():
    L = Layout(rp=2, kp=3, w=1)
    assert L.bounds == (0, 2, 5, 6) and L.size == 6
    v = L.pack([1.0, 2.0], np.arange(3.0), 7)
    assert v.dtype == np.float64 and v.tolist() == [1.0, 2.0, 0.0, 1.0, 2.0, 7.0]
    with pytest.raises(ValueError, match="packed field 'kp': 2 values, the layout has 3"):
        L.pack([1.0, 2.0], [1.0, 2.0], 7)
    with pytest.raises(ValueError, match="2 values for the 3 fields rp, kp, w"):
        L.pack([1.0, 2.0], [1.0, 2.0, 3.0])


ROBOT = ld.RobotParams.paper()
MODEL = ld.MassSplitModel(ROBOT, 0.5)
CONTROLLERS = {
    "ctc": lambda: ld.ComputedTorque(MODEL, 1500, 200),
    "pid": lambda: ld.PID(2500, 200, 350),
    "pdg": lambda: ld.PDGravity(MODEL, 1500, 200),
    "pdff": lambda: ld.PDFeedforward(MODEL, 1500, 200),
    "tsctc": lambda: ld.TaskSpaceCTC(MODEL, 1500, 200),
    "smc": lambda: ld.SlidingMode(MODEL, kp=1500.0, kv=200.0),
    "adrc": lambda: ld.ADRC(omega_c=30.0, omega_o=150.0, mass=[0.7, 0.7, 0.7]),
    "esopd": lambda: ld.ESOPDPlus(MODEL, 1500, 200, omega_o=150.0),
    "adaptive": lambda: ld.AdaptiveComputedTorque(ROBOT, adapt="all"),
}


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_each_controller_packs_its_declared_layout(name):
    ctrl = CONTROLLERS[name]()
    mod = importlib.import_module(type(ctrl).__module__)
    layout = mod.PARAMS
    assert ctrl.params.shape == (layout.size,)
    # the first field is where the law reads it: the robot, or the first gain
    first = next(iter(layout.sizes))
    want = {"rp": ROBOT.packed, "kp": getattr(ctrl, "kp", None), "m": getattr(ctrl, "mass", None)}
    n = layout.sizes[first]
    assert np.array_equal(ctrl.params[:n], np.ravel(want[first]))


def test_rigid_rod_plant_state_sits_where_its_layout_says():
    from lindelta.plants import rigid_rod

    plant = ld.RigidRodPlant(ROBOT)
    q = ld.kinematics.inverse(ROBOT, [0.0, 0.0, 0.5])
    plant.reset(q, np.array([0.1, 0.2, 0.3]))
    b = dict(zip(rigid_rod.PF.sizes, rigid_rod.PF.bounds))
    assert plant.pf.shape == (rigid_rod.PF.size,)
    assert np.array_equal(plant.pf[b["q"]:b["q"] + 3], q)
    assert np.array_equal(plant.pf[b["qd"]:b["qd"] + 3], [0.1, 0.2, 0.3])
    assert plant.pf[b["dt"]] == plant.physics_dt
