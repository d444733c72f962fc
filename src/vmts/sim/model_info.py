"""Small lookups in a compiled ``MjModel``, shared by both backends."""

from __future__ import annotations

import mujoco


def sensor_slice(model: mujoco.MjModel, i: int) -> slice:
    """Columns of sensor ``i`` in ``sensordata``."""
    adr = int(model.sensor_adr[i])
    return slice(adr, adr + int(model.sensor_dim[i]))


def actuated_joint_names(model: mujoco.MjModel) -> list[str]:
    """Names of the joints the actuators drive, in actuator order."""
    return [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
