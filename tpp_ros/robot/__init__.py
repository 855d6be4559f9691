"""Robot model: DH description, kinematics, inverse kinematics and dynamics (no paths here)."""

from tpp_ros.robot.model import load_robot, robot_from_dict, RobotModel

__all__ = ['RobotModel', 'load_robot', 'robot_from_dict']
