"""Plants: the simulated robot, each one module, registered by defining it.

See :mod:`lindelta.plants.base` for what a plant declares. The built-in
plants are declared here by name (:data:`BUILTIN`) and each module is
imported when its name, or its class, is first used: importing lindelta
does not load MuJoCo, ``make_plant("mujoco", ...)`` does.
"""

from .. import plugins as _plugins
from .._lazy import lazy_exports as _lazy_exports

#: the built-in plants: config name -> the module that defines it
BUILTIN = {"rigid-rod": "rigid_rod", "mujoco": "mujoco"}
#: name -> class, the built-ins declared (the same registry as base.PLANTS)
PLANTS = _plugins.registry("plant")
for _name, _mod in BUILTIN.items():
    PLANTS.declare(_name, f"{__name__}.{_mod}")

#: public name -> the module that defines it (imported on first access)
_LAZY = {"Plant": "base", "make_plant": "base", "READ_SIG": "base",
         "STEP_SIG": "base", "COMMON": "base", "RigidRodPlant": "rigid_rod",
         "MujocoPlant": "mujoco"}

__all__ = ["Plant", "PLANTS", "RigidRodPlant", "make_plant", "READ_SIG", "STEP_SIG", "COMMON",
           "BUILTIN"]


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY, globals())
