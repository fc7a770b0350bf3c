"""Plants: the simulated robot, behind one small interface.

A plant owns its physics engine and state. The simulation loop talks to it
only through::

    plant.name            str, e.g. "rigid-rod"
    plant.robot           RobotParams of the simulated robot
    plant.physics_dt      float, s
    plant.reset(q, qd)    put the robot at rest or moving at joint state (q, qd)
    plant.step(f, n)      advance n physics steps with actuator forces f (3,) N
                          held constant; returns None or a failure message
    plant.measure()       (q, qd, p): slider positions and velocities, and
                          the platform position as the engine sees it
    plant.sample_diagnostics()  dict of floats for this sample (may be empty)
    plant.summary()       dict of run-level diagnostics (maxima etc.)
    plant.settings()      dict describing the plant for results.json

Controllers never see a plant.
"""

from .rigid_rod import RigidRodPlant

__all__ = ["RigidRodPlant", "make_plant", "PLANTS"]

PLANTS = ("mujoco", "rigid-rod")


def make_plant(name: str, robot, **options):
    """Plant by name: ``"rigid-rod"`` or ``"mujoco"``."""
    from ..errors import ParameterError

    if name == "rigid-rod":
        return RigidRodPlant(robot, **options)
    if name == "mujoco":
        from .mujoco import MujocoPlant

        return MujocoPlant(robot, **options)
    raise ParameterError(f"unknown plant {name!r}; allowed: {', '.join(PLANTS)}")
