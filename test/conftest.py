"""Test configuration: shared helpers importable in any import mode, and the ROS fixture."""

import os
from pathlib import Path
import random
import sys

import pytest

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)


@pytest.fixture(scope='module')
def ros_context():
    """Give a fresh rclpy context on a random domain, discovery limited to this machine.

    rclpy is imported here, not at the top, so that the core's tests run without ROS.
    """
    import rclpy
    from rclpy.context import Context

    saved = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = str(random.randint(1, 232))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
