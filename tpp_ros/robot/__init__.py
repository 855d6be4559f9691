"""Robot model: DH description, kinematics, inverse kinematics and dynamics (no paths here)."""

from tpp_ros.robot.model import RobotModel, load_robot, robot_from_dict

__all__ = ['RobotModel', 'load_robot', 'robot_from_dict']
