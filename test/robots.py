"""Robot models for the tests: the PUMA of ``config/`` and random DH chains.

Plain functions, importable from any test module (``from robots import random_robot``; pytest
puts this directory on ``sys.path``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tpp_ros.robot.model import load_robot, robot_from_dict, RobotModel

CONFIG = Path(__file__).resolve().parent.parent / 'config'
PUMA_YAML = CONFIG / 'puma560.yaml'
PUMA_A3_PRINTED_YAML = CONFIG / 'puma560_a3_printed.yaml'


def puma() -> RobotModel:
    """Return the default PUMA 560 3R model (``config/puma560.yaml``)."""
    return load_robot(PUMA_YAML)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Return a uniformly random 3x3 rotation matrix."""
    quat = rng.normal(size=4)
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def random_inertia(rng: np.random.Generator, mass: float) -> np.ndarray:
    """Return a physically valid random inertia tensor about the centre of mass.

    Built from positive second moments ``s`` of the mass distribution along random principal
    axes, ``I = R m diag(s_y + s_z, s_x + s_z, s_x + s_y) R^T``, so it is symmetric, positive
    definite and satisfies the triangle inequalities.
    """
    s = rng.uniform(0.001, 0.05, size=3)
    principal = mass * np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
    R = random_rotation(rng)
    inertia = R @ np.diag(principal) @ R.T
    return 0.5 * (inertia + inertia.T)


def random_robot_dict(rng: np.random.Generator, n: int, prismatic: bool = True) -> dict:
    """Return the YAML-style mapping of a random n-joint DH robot (angles in radians).

    Random DH parameters, masses, centres of mass, inertias, nonzero actuator inertias, a
    random gravity vector of magnitude 9.81 and a random tool offset. With ``prismatic`` at
    least one joint (and, for n > 3, possibly more) is prismatic.
    """
    kinds = ['revolute'] * n
    if prismatic:
        count = int(rng.integers(1, max(2, n // 2 + 1)))
        for i in rng.choice(n, size=count, replace=False):
            kinds[i] = 'prismatic'
    gravity = rng.normal(size=3)
    gravity *= 9.81 / np.linalg.norm(gravity)
    joints = []
    for i, kind in enumerate(kinds):
        mass = float(rng.uniform(0.5, 10.0))
        joints.append({
            'name': f'joint_{i + 1}',
            'type': kind,
            'dh': {'a': float(rng.uniform(-0.5, 0.5)),
                   'alpha': float(rng.uniform(-np.pi, np.pi)),
                   'd': float(rng.uniform(-0.3, 0.3)),
                   'theta': float(rng.uniform(-np.pi, np.pi))},
            'link': {'mass': mass,
                     'com': rng.uniform(-0.2, 0.2, size=3).tolist(),
                     'inertia': random_inertia(rng, mass).tolist(),
                     'actuator_inertia': float(rng.uniform(0.01, 0.5))},
            'limits': {'torque': [-100.0, 100.0],
                       'position': [-3.0, 3.0] if kind == 'revolute' else [-0.5, 0.5]},
        })
    return {'name': f'random_{n}dof', 'angle_unit': 'rad', 'gravity': gravity.tolist(),
            'tool_offset': rng.uniform(-0.2, 0.2, size=3).tolist(), 'ik': {'solver': 'numeric'},
            'joints': joints}


def random_robot(rng: np.random.Generator, n: int, prismatic: bool = True) -> RobotModel:
    """Return a validated random n-joint DH robot (see :func:`random_robot_dict`)."""
    return robot_from_dict(random_robot_dict(rng, n, prismatic), source=f'<random {n}-dof>')


def random_states(rng: np.random.Generator, robot: RobotModel, count: int):
    """Return random (q, q', q'') batches of shape (count, n) inside plausible ranges."""
    n = robot.dof
    scale = np.where(robot.revolute, 1.0, 0.3)
    q = rng.uniform(-np.pi, np.pi, size=(count, n)) * scale
    qd = rng.uniform(-2.0, 2.0, size=(count, n)) * scale
    qdd = rng.uniform(-5.0, 5.0, size=(count, n)) * scale
    return q, qd, qdd
