"""tpp_ros: torque-limited time-optimal motion of manipulators along a given path.

The numerical core (``robot``, ``path``, ``planning``) is plain numpy/scipy and imports
no rclpy; ``node`` is the ROS 2 adapter and ``cli`` the command line.
"""

__version__ = '0.1.0'
