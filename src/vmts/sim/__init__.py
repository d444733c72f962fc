"""Physics backends; each hands the env the same ``SimState`` of torch tensors."""

from vmts.sim.backend import PhysicsBackend
from vmts.sim.mujoco_cpu import MujocoCpuSim
from vmts.sim.scene import build_scene
from vmts.sim.state import SimState

__all__ = ["MujocoCpuSim", "PhysicsBackend", "SimState", "build_scene"]
