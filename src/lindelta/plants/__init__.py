"""Plants: the simulated robot, each one module, registered by defining it.

See :mod:`lindelta.plants.base` for what a plant declares. The MuJoCo plant
is imported on first use (``make_plant("mujoco", ...)``), so importing
lindelta does not load MuJoCo.
"""

from .base import COMMON, PLANTS, READ_SIG, STEP_SIG, Plant, make_plant
from .rigid_rod import RigidRodPlant

__all__ = ["Plant", "PLANTS", "RigidRodPlant", "make_plant", "READ_SIG", "STEP_SIG", "COMMON"]


def __getattr__(name):
    if name == "MujocoPlant":
        from .mujoco import MujocoPlant
        return MujocoPlant
    raise AttributeError(name)
