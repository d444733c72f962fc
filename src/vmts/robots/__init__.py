"""Robot descriptions (MJCF) and their constants."""

from vmts.robots.p1 import JOINT_NAMES, P1, P1Spec, load_robot_spec, robot_xml

__all__ = ["JOINT_NAMES", "P1", "P1Spec", "load_robot_spec", "robot_xml"]
