"""The robot description: a standard Denavit-Hartenberg chain with link inertias and limits.

A robot is read from a YAML file (see ``config/puma560.yaml``) and validated on load: every
problem is a :class:`~tpp_ros.errors.TppError` of kind ``robot_model`` naming the key.

Conventions (the paper's Section 2, Eq. 1): the transform of link ``i`` is
``A_i = Rot_z(theta_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)``, with ``theta_i = q_i + theta``
for a revolute joint and ``d_i = q_i + d`` for a prismatic one. Link ``i`` carries frame ``i``
(its distal DH frame); its centre of mass and inertia tensor are given in that frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
import math
import os
from pathlib import Path
import reprlib
import stat

import numpy as np
import yaml

from tpp_ros.errors import TppError
from tpp_ros.heap import keep_freed_memory
from tpp_ros.robot.drives import Drives

# Every plan needs a robot model: from here on numpy's freed temporaries stay in the heap
# for the next ones instead of being faulted in again (see tpp_ros.heap).
keep_freed_memory()

_ANGLE_UNITS = {'deg': math.pi / 180.0, 'rad': 1.0}

#: Largest robot model file read, bytes. Robot files are a few KB (the PUMA's is 2 KB); 1 MiB
#: leaves room for comments and many joints, and keeps parsing well under a second.
MAX_ROBOT_FILE_BYTES = 1 << 20
#: Deepest nesting of YAML collections accepted. The format needs 6 (an inertia row in a link
#: of a joint); the composers recurse per level (libyaml's crashed the process on 100000).
MAX_YAML_DEPTH = 32
#: Most YAML nodes (keys, values, list items) accepted, counted with every alias expanded.
#: A 3-joint file has some 150 and a 50-joint one under 3000; a 1 KB file of nested aliases
#: expands to billions.
MAX_YAML_NODES = 10_000
#: Largest magnitude of a number in a robot file (lengths in m, masses in kg, torques in N m,
#: speeds in rad/s or m/s): far above any arm, and far from float overflow in the products
#: the dynamics form (a 401-digit integer cannot even be made a float). Limits may be .inf.
MAX_MODEL_NUMBER = 1e9
#: Longest robot and joint name accepted, characters (names go into every message).
MAX_NAME_CHARS = 256

#: The YAML loader: libyaml's when PyYAML has it (some 10 times faster), safe either way.
_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


@dataclass(frozen=True)
class RobotModel:
    """An n-joint serial arm. Arrays have one entry (or row) per joint, in SI units.

    Angles are radians here whatever the YAML used. ``inertia[i]`` is the 3x3 tensor of link
    ``i`` about its centre of mass, expressed in link frame ``i``. Immutable: a variant (other
    torque limits, say) is ``dataclasses.replace(robot, torque_max=...)``.
    """

    name: str
    joint_names: tuple
    revolute: np.ndarray          # (n,) bool; False = prismatic
    a: np.ndarray                 # (n,) m
    alpha: np.ndarray             # (n,) rad
    d: np.ndarray                 # (n,) m (offset for prismatic joints)
    theta: np.ndarray             # (n,) rad (offset for revolute joints)
    mass: np.ndarray              # (n,) kg
    com: np.ndarray               # (n, 3) m, in link frame
    inertia: np.ndarray           # (n, 3, 3) kg m^2 about the centre of mass, link frame
    actuator_inertia: np.ndarray  # (n,) kg m^2 (I^a of Eq. 15-16), reflected to the joint
    torque_min: np.ndarray        # (n,) N m (N for prismatic)
    torque_max: np.ndarray
    position_min: np.ndarray      # (n,) rad or m
    position_max: np.ndarray
    velocity_max: np.ndarray      # (n,) rad/s or m/s; inf when not given
    acceleration_max: np.ndarray  # (n,) rad/s^2 or m/s^2; inf when not given
    gravity: np.ndarray           # (3,) m/s^2 in the base frame
    tool_offset: np.ndarray       # (3,) end point in the last link frame, m
    ik_solver: str                # 'puma3r' (closed form), 'numeric' or 'urdf'
    source: str = ''              # file it was read from, for messages
    #: Friction, torque-speed limits, gear ratio and rotor inertia per joint
    #: (:class:`tpp_ros.robot.drives.Drives`); None: ideal drives (none of these terms).
    #: The reflected rotor inertia r^2 I_m is already part of ``actuator_inertia``.
    drives: Drives | None = None
    #: The generic serial chain (:class:`~tpp_ros.robot.serial_chain.SerialChain`) of a URDF
    #: robot; None for a DH model. Its kinematics and dynamics are the robot's.
    chain: object = None

    @cached_property
    def kinematics(self):
        """The kinematics object of this robot (see :mod:`tpp_ros.robot.robot_kinematics`).

        A 3-joint DH model keeps today's DH code (:class:`DHKinematics`); a URDF robot, and a
        DH model of any other number of joints, the generic chain (:class:`SerialKinematics`).
        """
        from tpp_ros.robot import robot_kinematics as rk           # it imports this module
        if self.chain is not None:
            return rk.SerialKinematics(self.chain)
        if self.dof == 3:
            return rk.DHKinematics(self)
        from tpp_ros.robot.serial_chain import chain_from_robot_model
        return rk.SerialKinematics(chain_from_robot_model(self))

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.joint_names)

    @property
    def drive_model(self) -> Drives:
        """The drives record, the neutral one (every term zero) when none was given."""
        return self.drives if self.drives is not None else Drives.none(self.dof)

    def pseudo_inertia(self) -> np.ndarray:
        """Return the 4x4 pseudo-inertia matrices J_i of the links (the I_i of Eq. 15), (n,4,4).

        ``J = [[ (tr(I_o)/2) 1 - I_o , m c ], [ m c^T, m ]]`` with ``I_o`` the inertia about the
        link frame origin (parallel-axis theorem on the centre-of-mass tensor).
        """
        n = self.dof
        pseudo = np.zeros((n, 4, 4))
        for i in range(n):
            c = self.com[i]
            m = self.mass[i]
            inertia_origin = self.inertia[i] + m * (c @ c * np.eye(3) - np.outer(c, c))
            pseudo[i, :3, :3] = 0.5 * np.trace(inertia_origin) * np.eye(3) - inertia_origin
            pseudo[i, :3, 3] = m * c
            pseudo[i, 3, :3] = m * c
            pseudo[i, 3, 3] = m
        return pseudo


def load_robot(source, base_link: str | None = None, tip_link: str | None = None,
               physical_inertia: bool = False) -> RobotModel:
    """Read a robot: a YAML file (DH), or a URDF file or its XML text (``robot_description``).

    A URDF is recognised by the suffix ``.urdf``/``.xml`` or by text starting with ``<``
    (XML); ``base_link``/``tip_link`` choose its chain (default: the root link and the single
    leaf), see :func:`tpp_ros.robot.urdf.load_urdf`. ``physical_inertia`` (URDF only) also
    requires the triangle inequality of the principal moments; off by default, as for the
    YAML, which checks positive definiteness only (the paper's radii of gyration violate it).
    For a YAML file base_link and tip_link must be None.
    """
    if _is_urdf(source):
        return load_urdf_robot(source, base_link, tip_link, physical_inertia)
    if base_link is not None or tip_link is not None:
        raise TppError('robot_model', f'{source}: base_link and tip_link choose the chain of a '
                       'URDF; this is a YAML (DH) robot file')
    return load_yaml_robot(source)


def _is_urdf(source) -> bool:
    if isinstance(source, bytes):
        return source.lstrip()[:1] == b'<'
    if isinstance(source, str) and source.lstrip()[:1] == '<':
        return True
    return Path(str(source)).suffix.lower() in ('.urdf', '.xml')


def load_urdf_robot(source, base_link=None, tip_link=None,
                    physical_inertia: bool = False) -> RobotModel:
    """Read a URDF (path or XML text) into a RobotModel owning its serial chain."""
    from tpp_ros.robot.urdf import load_urdf                      # it imports this module
    return robot_from_chain(load_urdf(source, base_link, tip_link,
                                      physical_inertia=physical_inertia))


def robot_from_chain(chain) -> RobotModel:
    """Return the RobotModel of a :class:`~tpp_ros.robot.serial_chain.SerialChain`.

    Limits, masses and gravity are copied (what the planner reads); the DH arrays are NaN (a
    URDF has none): kinematics and dynamics are the chain's (``robot.kinematics``). The
    joints' ``<dynamics damping friction>`` become the drives' viscous and Coulomb friction.
    """
    n = chain.dof
    nan = np.full(n, np.nan)
    drives = None
    if np.any(chain.damping) or np.any(chain.friction):
        # <dynamics damping friction>: viscous (N m s/rad) and Coulomb (N m) joint friction
        from tpp_ros.robot.drives import Drives                  # it imports this module
        drives = dataclasses.replace(Drives.none(n), viscous=np.array(chain.damping, float),
                                     coulomb=np.array(chain.friction, float))
    return RobotModel(
        name=chain.name or 'robot', joint_names=tuple(chain.joint_names),
        revolute=np.array(chain.revolute, dtype=bool), a=nan, alpha=nan, d=nan, theta=nan,
        mass=np.array(chain.mass), com=np.array(chain.com), inertia=np.array(chain.inertia),
        actuator_inertia=np.array(chain.armature), torque_min=np.array(chain.torque_min),
        torque_max=np.array(chain.torque_max), position_min=np.array(chain.position_min),
        position_max=np.array(chain.position_max), velocity_max=np.array(chain.velocity_max),
        acceleration_max=np.array(chain.acceleration_max), gravity=np.array(chain.gravity),
        tool_offset=np.array(chain.tool[:3, 3]), ik_solver='urdf', source=chain.source,
        chain=chain, drives=drives)


def load_yaml_robot(path) -> RobotModel:
    """Read and validate a robot YAML file (see ``config/puma560.yaml`` for the format).

    What comes from outside is bounded before it is read or computed on: only a regular file
    of at most MAX_ROBOT_FILE_BYTES, YAML of at most MAX_YAML_DEPTH levels and
    MAX_YAML_NODES nodes once aliases are expanded, and numbers of at most MAX_MODEL_NUMBER.
    Every problem, whatever its cause, is a TppError('robot_model') naming the file.
    """
    path = Path(path)
    text = _read_text(path)
    try:
        _check_yaml_shape(text, path)
        data = yaml.load(text, Loader=_YAML_LOADER)
    except yaml.YAMLError as exc:
        raise TppError('robot_model', f'{path}: not valid YAML ({exc})') from None
    except (RecursionError, MemoryError, OverflowError) as exc:
        raise TppError('robot_model', f'{path}: cannot be parsed as a robot model '
                       f'({type(exc).__name__})') from None
    return robot_from_dict(data, source=str(path))


def _read_text(path: Path) -> str:
    """Return the text of a regular file of at most MAX_ROBOT_FILE_BYTES (UTF-8).

    The type and size are checked before the file is opened (a FIFO would block the open, a
    device such as /dev/zero never ends), and again on the open descriptor (the path may
    have changed in between); the read itself is bounded too (a /proc file reports size 0).
    """
    try:
        _require_regular(path, os.stat(path))
        fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0)
                     | getattr(os, 'O_NOCTTY', 0))
        with os.fdopen(fd, 'rb') as stream:
            _require_regular(path, os.fstat(stream.fileno()))
            raw = stream.read(MAX_ROBOT_FILE_BYTES + 1)
    except (OSError, ValueError) as exc:            # ValueError: a NUL in the path
        raise TppError('robot_model', f'cannot read robot model file {str(path)!r}: '
                       f'{getattr(exc, "strerror", None) or exc}') from None
    if len(raw) > MAX_ROBOT_FILE_BYTES:
        _too_large(path)
    try:
        return raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise TppError('robot_model', f'{path}: not a YAML text file (not UTF-8: byte '
                       f'{exc.start})') from None


def _require_regular(path: Path, status: os.stat_result) -> None:
    mode = status.st_mode
    if not stat.S_ISREG(mode):
        kind = ('a directory' if stat.S_ISDIR(mode) else 'a FIFO' if stat.S_ISFIFO(mode)
                else 'a device' if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else 'a socket' if stat.S_ISSOCK(mode) else 'not a regular file')
        raise TppError('robot_model', f'cannot read robot model file {str(path)!r}: it is '
                       f'{kind}, not a regular file')
    if status.st_size > MAX_ROBOT_FILE_BYTES:
        _too_large(path, status.st_size)


def _too_large(path: Path, size: int | None = None) -> None:
    got = f'{size} bytes' if size is not None else 'more'
    raise TppError('robot_model', f'{path}: a robot model file may hold at most '
                   f'{MAX_ROBOT_FILE_BYTES} bytes (MAX_ROBOT_FILE_BYTES), this one holds {got}')


def _check_yaml_shape(text: str, path: Path) -> None:
    """Refuse YAML nested deeper than MAX_YAML_DEPTH or of more than MAX_YAML_NODES nodes.

    One pass over the parser's events, before anything is built: nodes are counted as if
    every alias were expanded (what the validation and any message would walk through), so
    that a small file of nested aliases (an "alias bomb") is refused, and the depth is bounded
    before the composer (recursive, in C with libyaml) sees the document.
    """
    def fail(why):
        raise TppError('robot_model', f'{path}: {why}')

    stack = [[0, None]]            # per open collection: expanded node count, anchor
    sizes = {}                     # anchor -> expanded node count of its (closed) node
    for event in yaml.parse(text, Loader=_YAML_LOADER):
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            stack.append([1, event.anchor])
            if len(stack) - 1 > MAX_YAML_DEPTH:
                fail(f'YAML nested deeper than {MAX_YAML_DEPTH} levels (MAX_YAML_DEPTH)')
            continue
        if isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            count, anchor = stack.pop()
        elif isinstance(event, yaml.ScalarEvent):
            count, anchor = 1, event.anchor
        elif isinstance(event, yaml.AliasEvent):
            anchor = None
            if event.anchor not in sizes:
                if any(frame[1] == event.anchor for frame in stack):
                    fail(f'the alias *{event.anchor} refers to a node that contains it (a '
                         'recursive structure)')
                count = 1          # undefined: the composer names it
            else:
                count = sizes[event.anchor]
        else:
            continue
        if anchor is not None:
            sizes[anchor] = count
        stack[-1][0] += count
        if stack[-1][0] > MAX_YAML_NODES:
            fail(f'more than {MAX_YAML_NODES} YAML nodes with the aliases expanded '
                 '(MAX_YAML_NODES): robot files are a few hundred; aliases nested into an '
                 '"alias bomb"?')


def robot_from_dict(data, source: str = '<dict>') -> RobotModel:
    """Build a validated :class:`RobotModel` from the parsed YAML mapping.

    Every problem is a TppError('robot_model') naming the source (and the key where one is to
    blame): also what the checks below did not foresee, such as an arithmetic overflow.
    """
    try:
        return _build_robot(data, source)
    except TppError:
        raise
    except (ArithmeticError, MemoryError, RecursionError, TypeError, ValueError) as exc:
        raise TppError('robot_model', f'{source}: cannot be read as a robot model '
                       f'({type(exc).__name__}: {_short(str(exc))})') from None


def _build_robot(data, source: str) -> RobotModel:
    reader = _Reader(source)
    if not isinstance(data, dict):
        reader.fail('', 'the file must hold a mapping with keys name, joints, ...')
    unit = reader.choice(data, 'angle_unit', ('deg', 'rad'), default='deg')
    scale = _ANGLE_UNITS[unit]
    joints = reader.get(data, 'joints')
    if not isinstance(joints, list) or not joints:
        reader.fail('joints', 'must be a non-empty list of joints')

    names, revolute, dh, inertial, limits, drives = [], [], [], [], [], []
    for i, joint in enumerate(joints):
        key = f'joints[{i}]'
        if not isinstance(joint, dict):
            reader.fail(key, 'must be a mapping')
        names.append(reader.name(joint, 'name', key))
        kind = reader.choice(joint, 'type', ('revolute', 'prismatic'), key, 'revolute')
        is_rev = kind == 'revolute'
        revolute.append(is_rev)
        dh.append(_read_dh(reader, joint, f'{key}.dh', scale))
        inertial.append(_read_link(reader, joint, f'{key}.link'))
        limits.append(_read_limits(reader, joint, f'{key}.limits', scale if is_rev else 1.0))
        drives.append(_read_drive(reader, joint, f'{key}.drive', scale if is_rev else 1.0))
    if len(set(names)) != len(names):
        reader.fail('joints[].name', f'joint names must be unique, got {names}')

    gravity = reader.vector(data, 'gravity', 3, default=[0.0, 0.0, -9.81])
    tool = reader.vector(data, 'tool_offset', 3, default=[0.0, 0.0, 0.0])
    ik = data.get('ik', {}) or {}
    if not isinstance(ik, dict):
        reader.fail('ik', f'must be a mapping with key solver, got {_short(ik)}')
    ik_solver = reader.choice(ik, 'solver', ('puma3r', 'numeric'), 'ik', 'numeric')
    lim = np.array(limits, dtype=float)  # (n, 6): the tuples of _read_limits
    drive_record = _drive_record(drives)
    rotor = np.array([v[3] for v in inertial])
    if drive_record is not None:
        rotor = rotor + drive_record.reflected_inertia
    model = RobotModel(
        name=reader.name(data, 'name', default=Path(source).stem or 'robot'),
        joint_names=tuple(names),
        revolute=np.array(revolute, dtype=bool),
        a=np.array([v[0] for v in dh]), alpha=np.array([v[1] for v in dh]),
        d=np.array([v[2] for v in dh]), theta=np.array([v[3] for v in dh]),
        mass=np.array([v[0] for v in inertial]),
        com=np.array([v[1] for v in inertial]),
        inertia=np.array([v[2] for v in inertial]),
        actuator_inertia=rotor,
        torque_min=lim[:, 0], torque_max=lim[:, 1],
        position_min=lim[:, 2], position_max=lim[:, 3],
        velocity_max=lim[:, 4], acceleration_max=lim[:, 5],
        gravity=gravity, tool_offset=tool, ik_solver=ik_solver, source=source,
        drives=drive_record)
    if ik_solver == 'puma3r':
        _check_puma3r(reader, model)
    return model


def _read_dh(reader, joint, key, scale):
    dh = reader.get(joint, 'dh', key.rsplit('.', 1)[0])
    if not isinstance(dh, dict):
        reader.fail(key, 'must be a mapping with a, alpha, d, theta')
    return (reader.number(dh, 'a', key), reader.number(dh, 'alpha', key) * scale,
            reader.number(dh, 'd', key, default=0.0),
            reader.number(dh, 'theta', key, default=0.0) * scale)


def _read_link(reader, joint, key):
    link = reader.get(joint, 'link', key.rsplit('.', 1)[0])
    if not isinstance(link, dict):
        reader.fail(key, 'must be a mapping with mass, com and inertia or radii_of_gyration')
    mass = reader.number(link, 'mass', key)
    if mass < 0.0:
        reader.fail(f'{key}.mass', f'must not be negative, got {mass}')
    com = reader.vector(link, 'com', 3, key)
    if 'inertia' in link and 'radii_of_gyration' in link:
        reader.fail(key, 'give either inertia or radii_of_gyration, not both')
    if 'inertia' in link:
        inertia = reader.matrix(link, 'inertia', key)
    elif 'radii_of_gyration' in link:
        radii = reader.vector(link, 'radii_of_gyration', 3, key)
        inertia = mass * np.diag(radii ** 2)   # the paper's Table 2: I = m diag(Kx^2, Ky^2, Kz^2)
    else:
        reader.fail(f'{key}.inertia', 'missing: give inertia (3x3) or radii_of_gyration (3)')
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12):
        reader.fail(f'{key}.inertia', 'must be symmetric')
    eig = np.linalg.eigvalsh(inertia)
    if mass > 0.0 and eig.min() <= 0.0:
        reader.fail(f'{key}.inertia', f'must be positive definite, eigenvalues {eig}')
    if mass == 0.0 and (eig.min() < 0.0 or eig.max() > 0.0):
        reader.fail(f'{key}.inertia', 'a massless link must have zero inertia')
    rotor = reader.number(link, 'actuator_inertia', key, default=0.0)
    if rotor < 0.0:
        reader.fail(f'{key}.actuator_inertia', f'must not be negative, got {rotor}')
    return mass, com, inertia, rotor


def _read_limits(reader, joint, key, scale):
    lim = reader.get(joint, 'limits', key.rsplit('.', 1)[0])
    if not isinstance(lim, dict):
        reader.fail(key, 'must be a mapping with torque, position, ...')
    tau = reader.vector(lim, 'torque', 2, key, finite=False)
    pos = reader.vector(lim, 'position', 2, key, default=[-np.inf, np.inf], finite=False) * scale
    vel = reader.positive(lim, 'velocity', key) * scale
    acc = reader.positive(lim, 'acceleration', key) * scale
    if not tau[0] < tau[1]:
        reader.fail(f'{key}.torque', f'needs min < max, got {list(tau)}')
    if not pos[0] < pos[1]:
        reader.fail(f'{key}.position', f'needs min < max, got {list(pos)}')
    return (tau[0], tau[1], pos[0], pos[1], vel, acc)


#: Keys of a joint's optional ``drive`` mapping (see docs/drives.md).
DRIVE_KEYS = ('viscous', 'coulomb', 'stall_torque', 'no_load_speed', 'speed_table',
              'gear_ratio', 'rotor_inertia')
#: Most points of a torque-speed table.
MAX_SPEED_TABLE_POINTS = 256


def _read_drive(reader, joint, key, scale):
    """Read a joint's optional ``drive`` mapping; None when absent.

    Units: viscous N m s/rad (N s/m), coulomb and stall_torque N m (N), no_load_speed and the
    table's speeds in angle_unit/s like ``limits.velocity`` (m/s for a prismatic joint),
    rotor_inertia kg m^2 (on the motor side), gear_ratio motor turns per joint turn.
    """
    drive = joint.get('drive')
    if drive is None:
        return None
    if not isinstance(drive, dict):
        reader.fail(key, f'must be a mapping with keys {list(DRIVE_KEYS)}, got {_short(drive)}')
    unknown = sorted(str(k) for k in drive if k not in DRIVE_KEYS)
    if unknown:
        reader.fail(f'{key}.{unknown[0]}', f'unknown key (known: {list(DRIVE_KEYS)})')

    def non_negative(name, default=0.0):
        value = reader.number(drive, name, key, default=default)
        if value < 0.0:
            reader.fail(f'{key}.{name}', f'must not be negative, got {value}')
        return value

    viscous = non_negative('viscous')
    coulomb = non_negative('coulomb')
    rotor = non_negative('rotor_inertia')
    gear = reader.number(drive, 'gear_ratio', key, default=1.0)
    if gear <= 0.0:
        reader.fail(f'{key}.gear_ratio', f'must be positive, got {gear}')
    if (gear ** 2) * rotor > MAX_MODEL_NUMBER:
        reader.fail(f'{key}.rotor_inertia', f'reflected inertia gear_ratio^2 rotor_inertia '
                    f'must be at most {MAX_MODEL_NUMBER:g} (MAX_MODEL_NUMBER)')
    stall, no_load = np.inf, np.inf
    if drive.get('stall_torque') is not None or drive.get('no_load_speed') is not None:
        for name in ('stall_torque', 'no_load_speed'):
            if drive.get(name) is None:
                reader.fail(f'{key}.{name}', 'is missing: a torque-speed line needs both '
                            'stall_torque and no_load_speed')
        stall = reader.positive(drive, 'stall_torque', key)
        no_load = reader.positive(drive, 'no_load_speed', key) * scale
    table = None
    if drive.get('speed_table') is not None:
        table = _read_speed_table(reader, drive['speed_table'], f'{key}.speed_table', scale)
    return viscous, coulomb, stall, no_load, table, gear, rotor


def _read_speed_table(reader, value, key, scale):
    if (not isinstance(value, list) or not 2 <= len(value) <= MAX_SPEED_TABLE_POINTS
            or not all(isinstance(p, list) and len(p) == 2 for p in value)):
        reader.fail(key, f'must be a list of 2 to {MAX_SPEED_TABLE_POINTS} [speed, torque] '
                    f'pairs, got {_short(value)}')
    what = 'a list of [speed, torque] pairs of finite numbers'
    speeds = np.array([reader.scalar(p[0], key, True, what) for p in value]) * scale
    torques = np.array([reader.scalar(p[1], key, True, what) for p in value])
    if speeds[0] != 0.0 or np.any(np.diff(speeds) <= 0.0):
        reader.fail(key, f'speeds must start at 0 and increase, got {(speeds / scale).tolist()}')
    if np.any(torques < 0.0) or np.any(np.diff(torques) > 0.0) or torques[0] <= 0.0:
        reader.fail(key, f'torques must be non-negative, not increase with speed and start '
                    f'positive, got {torques.tolist()}')
    return speeds, torques


def _drive_record(drives):
    """Return the Drives record of the joints' drive mappings; None if no joint has one."""
    if all(d is None for d in drives):
        return None
    neutral = (0.0, 0.0, np.inf, np.inf, None, 1.0, 0.0)
    rows = [neutral if d is None else d for d in drives]
    col = [np.array([r[i] for r in rows], dtype=float) for i in (0, 1, 2, 3, 5, 6)]
    return Drives(viscous=col[0], coulomb=col[1], stall_torque=col[2], no_load_speed=col[3],
                  tables=tuple(r[4] for r in rows), gear_ratio=col[4], rotor_inertia=col[5])


def _check_puma3r(reader, model):
    """Check the PUMA-type geometry of the paper's Table 1 that the closed-form IK assumes."""
    ok = (model.dof == 3 and model.revolute.all()
          and np.allclose(model.alpha, [-np.pi / 2, 0.0, np.pi / 2], atol=1e-9)
          and abs(model.a[0]) < 1e-12 and abs(model.d[0]) < 1e-12 and abs(model.d[1]) < 1e-12
          and np.allclose(model.tool_offset[:2], 0.0, atol=1e-12))
    if not ok:
        reader.fail('ik.solver', 'puma3r needs 3 revolute joints with alpha = (-90, 0, 90) deg, '
                    'a1 = d1 = d2 = 0 and a tool offset along z3; use solver: numeric')


class _Reader:
    """Typed access to a YAML mapping, failing with the key's full name."""

    def __init__(self, source):
        self.source = source

    def fail(self, key, message):
        where = f' key {key!r}' if key else ''
        raise TppError('robot_model', f'{self.source}:{where} {message}')

    def get(self, mapping, name, parent='', default=None):
        key = f'{parent}.{name}' if parent else name
        if name not in mapping or mapping[name] is None:
            if default is not None:
                return default
            self.fail(key, 'is missing')
        return mapping[name]

    def number(self, mapping, name, parent='', default=None):
        value = self.get(mapping, name, parent, default)
        key = f'{parent}.{name}' if parent else name
        return self.scalar(value, key)

    def scalar(self, value, key, finite=True, what='a number', nan='must be finite'):
        """Return ``value`` as a float: a number, not NaN, at most MAX_MODEL_NUMBER in size.

        Infinite values are accepted only when ``finite`` is False (limits: unlimited);
        ``what`` and ``nan`` word the messages.
        """
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f'must be {what}, got {_short(value)}')
        if isinstance(value, int) and abs(value) > MAX_MODEL_NUMBER:   # before float()
            self.fail(key, f'must be at most {MAX_MODEL_NUMBER:g} in magnitude '
                      f'(MAX_MODEL_NUMBER), got {_short(value)}')
        value = float(value)
        if math.isnan(value):
            self.fail(key, f'{nan}, got {value!r}')
        if math.isinf(value):
            if finite:
                self.fail(key, f'must be finite, got {value!r}')
        elif abs(value) > MAX_MODEL_NUMBER:
            self.fail(key, f'must be at most {MAX_MODEL_NUMBER:g} in magnitude '
                      f'(MAX_MODEL_NUMBER), got {value!r}')
        return value

    def name(self, mapping, name, parent='', default=None):
        """Read a name: a string (or a number, taken as its text) of MAX_NAME_CHARS at most."""
        value = self.get(mapping, name, parent, default)
        key = f'{parent}.{name}' if parent else name
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            self.fail(key, f'must be a string, got {_short(value)}')
        text = str(value)
        if not text or len(text) > MAX_NAME_CHARS:
            self.fail(key, f'must be a string of 1 to {MAX_NAME_CHARS} characters, got '
                      f'{len(text)}')
        return text

    def positive(self, mapping, name, parent):
        """Read an optional positive limit; absent or null means unlimited (inf)."""
        if mapping.get(name) is None:
            return np.inf
        value = self.number(mapping, name, parent)
        if value <= 0.0:
            self.fail(f'{parent}.{name}', f'must be positive, got {value}')
        return value

    def vector(self, mapping, name, length, parent='', default=None, finite=True):
        """Read a list of ``length`` numbers; +-inf only when ``finite`` is False (limits)."""
        value = self.get(mapping, name, parent, default)
        key = f'{parent}.{name}' if parent else name
        what = f'a list of {length} numbers'
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.fail(key, f'must be {what}, got {_short(value)}')
        return np.array([self.scalar(v, key, finite, what, 'must not contain NaN')
                         for v in value])

    def matrix(self, mapping, name, parent):
        value = self.get(mapping, name, parent)
        key = f'{parent}.{name}'
        what = 'a 3x3 list of finite numbers'
        if not (isinstance(value, list) and len(value) == 3
                and all(isinstance(row, list) and len(row) == 3 for row in value)):
            self.fail(key, f'must be {what}, got {_short(value)}')
        return np.array([[self.scalar(v, key, True, what, f'must be {what}') for v in row]
                         for row in value])

    def choice(self, mapping, name, options, parent='', default=None):
        value = self.get(mapping, name, parent, default)
        key = f'{parent}.{name}' if parent else name
        if not isinstance(value, str) or value not in options:
            self.fail(key, f'must be one of {list(options)}, got {_short(value)}')
        return value


def _short(value, limit: int = 80) -> str:
    """Return the repr of a value from a file, cut to ``limit`` characters for messages."""
    text = reprlib.Repr()
    text.maxstring = text.maxother = text.maxlong = limit
    out = text.repr(value)
    return out if len(out) <= limit else out[:limit - 3] + '...'
