"""The ROS 2 planning node ``tpp_planner``: control points in, JointTrajectory and cycle time out.

A thin adapter around :func:`tpp_ros.planner.plan_request`: parameters, message conversion
(:mod:`tpp_ros.ros.conversions`), logging and status. Interface (names are relative, so they
remap):

- subscribes ``control_points`` (geometry_msgs/PoseArray, reliable, keep all): positions for
  3-joint chains, poses (with the orientations) for 6-joint chains;
- with ``robot_model: robot_description``, subscribes ``robot_description`` (std_msgs/String,
  reliable, transient local, depth 1, as robot_state_publisher publishes it): each URDF
  received (bounded, checked, plannable) is the robot from the next request on; until one
  arrives requests get an ERROR status saying the node waits for it;
- publishes ``joint_trajectory`` (trajectory_msgs/JointTrajectory), then ``cycle_time``
  (std_msgs/Float64), then ``~/status`` (diagnostic_msgs/DiagnosticStatus, one per request)
  and the same status in a DiagnosticArray on ``/diagnostics`` (absolute: where the ROS
  diagnostics tools look); ``~/path`` (nav_msgs/Path) and ``~/markers``
  (visualization_msgs/MarkerArray), transient local, show the last plan in RViz;
- service ``~/plan`` (std_srvs/Trigger) plans the ``control_points`` parameter (on a 6-joint
  chain with the ``control_orientations`` quaternions);
- subscribes ``joint_states`` (sensor_msgs/JointState, best effort, depth 10: matches reliable
  and best-effort publishers, e.g. joint_state_broadcaster): a state younger than
  ``joint_state_timeout`` is where the arm is, the path is planned from it
  (:mod:`tpp_ros.approach`; the model's joints by name, others ignored); none or a stale one:
  the fastest branch. The status says which (``start_state``);
- parameters: the table in :mod:`tpp_ros.ros.parameters` (declared, described, checked).

Requests are planned one at a time, in arrival order, by a worker thread fed from a bounded
queue (``queue_depth``, 100): the executor thread only converts messages and queues them, so
it keeps taking requests while one is planned. A request that finds the queue full is refused
at once with an ERROR status and a warning, never dropped silently.

Life cycle: :func:`main` installs its own SIGINT and SIGTERM handlers (not rclpy's, which shut
the context down from another thread and can leave the main thread waiting in the executor for
good) and spins with a timeout, so a signal is acted on within ``_SPIN_PERIOD``. Shutdown
(:meth:`PlannerNode.stop_requests`, then ``destroy_node``) gives a plan under way
``_GRACE`` s to finish and publish; every request that will not be planned then, queued or in
flight, gets an ERROR status "node shutting down" (a ``~/plan`` call a failure answer). A
plan's trajectory, cycle time and status go out together or not at all.
"""

from __future__ import annotations

from contextlib import contextmanager
import ctypes
import dataclasses
from dataclasses import dataclass, field, replace
import os
from pathlib import Path
import queue
import re
import signal
import stat
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path as PathMsg
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from tpp_ros.approach import ApproachedPlan
from tpp_ros.errors import TppError
from tpp_ros.path import path_from_points
from tpp_ros.path_design import DesignOptions
from tpp_ros.planner import plan_request, PlanOptions, require_plannable, with_conventional
from tpp_ros.robot.drives import validate_payload, with_payload
from tpp_ros.robot.model import load_robot, RobotModel
from tpp_ros.robot.urdf import MAX_URDF_BYTES
from tpp_ros.ros import conversions, joint_states, parameters as parameter_table, \
    visualization
from tpp_ros.ros.parameters import resolve_robot_path, ROBOT_DESCRIPTION

NODE_NAME = 'tpp_planner'
#: Where ROS tools read diagnostics (absolute: rqt_robot_monitor, diagnostic_aggregator).
DIAGNOSTICS_TOPIC = '/diagnostics'
#: Requests waiting to be planned, at most; one more is refused with an ERROR status.
QUEUE_DEPTH = 100
#: How long shutdown lets a plan under way finish and publish, s; after that the request is
#: answered "node shutting down" and the plan's outputs are never published.
_GRACE = 0.25
#: How long the main thread waits in the executor at a time, s (a stop signal is acted on
#: within this).
_SPIN_PERIOD = 0.1
#: How long shutdown waits for the last messages to be acknowledged and the ~/plan answers to
#: go out, s (acknowledgements come within milliseconds on an idle machine; this bounds it).
_FLUSH_TIMEOUT = 0.5
#: How long the ~/plan service stays after the answers given at shutdown, s.
_ANSWER_LINGER = 0.2
#: After a stop signal the process leaves within this, s, whatever blocks (a watchdog).
_SHUTDOWN_LIMIT = 2.0
#: The duplicate-name check looks at the graph this often, s, this many times after start-up
#: (discovery between processes takes up to ~3 s).
_NAME_CHECK_PERIOD = 1.0
_NAME_CHECKS = 5
#: How robot_state_publisher publishes robot_description: the last one kept for late joiners.
DESCRIPTION_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The ~/plan answer to a request that shutdown leaves unplanned.
SHUTDOWN_REPLY = 'node shutting down: request not planned'


@dataclass(frozen=True)
class Settings:
    """The parameters in force, validated; a request is planned with those of its arrival."""

    #: None while ``robot_model: robot_description`` waits for its first description.
    robot: RobotModel | None
    robot_path: str
    options: PlanOptions
    publish_effort: bool
    base_frame: str
    control_points: np.ndarray
    optimize_path: bool = False
    #: Every parameter's value in force, by name (the table tpp_ros.ros.parameters).
    values: dict = field(default_factory=dict)
    #: The robot as its file holds it, before the payload parameters (``robot`` has them).
    model: RobotModel | None = None
    #: The ~/plan orientations (m, 4): one quaternion for all control points or one each.
    control_orientations: np.ndarray | None = None


@dataclass(frozen=True)
class NodeError:
    """A failure of the node, not of the request: kind ``internal`` or ``shutdown``.

    Has what a status needs of a :class:`TppError` (kind, reason, s, joint, describe()).
    """

    kind: str
    reason: str
    s: float | None = None
    joint: str | None = None

    def describe(self) -> str:
        """Return ``kind: reason``, as :meth:`TppError.describe` does."""
        return f'{self.kind}: {self.reason}'


class _Abandoned(BaseException):
    """Raised inside the worker thread to end a plan that shutdown no longer waits for."""


def _interrupt(thread: threading.Thread):
    """Raise :class:`_Abandoned` in ``thread`` at its next bytecode (CPython's async exception).

    A plan cannot be cancelled from outside otherwise; left running, it would keep the CPU and
    the GIL from the shutdown, which then takes seconds instead of a fraction of one.
    """
    if thread.ident is not None and thread.is_alive():
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident),
                                                   ctypes.py_object(_Abandoned))


SHUTTING_DOWN = NodeError('shutdown', 'node shutting down: request not planned')


def internal_error(exc: BaseException) -> NodeError:
    """Describe an unexpected exception (a bug, MemoryError) as a status error, type first."""
    text = ' '.join(str(exc).split())
    name = type(exc).__name__
    return NodeError('internal', f'internal error {name}' + (f': {text}' if text else ''))


@dataclass(eq=False)
class _Request:
    number: int
    source: str
    settings: Settings
    points: np.ndarray | None = None
    error: TppError | None = None      # rejected on arrival (frame, NaN, empty)
    reply: Future | None = None        # the ~/plan service waits on it
    frame_id: str = ''                 # of the request message: the displays' frame
    answered: bool = False             # its status is out (under PlannerNode._answer_lock)


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO'),
                       (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
                       (stat.S_ISSOCK, 'a socket')):
        if test(mode):
            return kind
    return 'not a regular file'


def _with_payload_parameters(model: RobotModel, values: dict) -> RobotModel:
    """Return ``model`` with the payload_* parameters merged in (TppError naming a bad one)."""
    names = ('payload_mass', 'payload_com', 'payload_inertia')
    inertia = list(values['payload_inertia'])
    try:
        mass, com, tensor = validate_payload(values['payload_mass'], list(values['payload_com']),
                                             inertia if any(inertia) or len(inertia) != 6
                                             else None, names=names)
    except ValueError as exc:
        raise TppError('invalid_input', str(exc)) from None
    return model if mass == 0.0 else with_payload(model, mass, com, tensor)


def load_robot_file(path: Path, base_link: str | None = None,
                    tip_link: str | None = None) -> RobotModel:
    """Load the robot model at ``path``; every problem, whatever raised it, is a TppError.

    Only a regular file is opened: a FIFO, a device such as ``/dev/zero`` or a directory is
    refused from its ``stat`` alone, so that nothing blocks on the read or reads without
    end. (The loader bounds the size and the content.)
    """
    try:
        mode = path.stat().st_mode
    except OSError:
        mode = None   # missing or unreadable: the loader names the problem
    if mode is not None and not stat.S_ISREG(mode):
        raise TppError('robot_model', f'cannot read robot model file {str(path)!r}: it is '
                       f'{_file_kind(mode)}, not a regular file')
    try:
        if base_link is None and tip_link is None:
            return load_robot(path)
        return load_robot(path, base_link, tip_link)
    except TppError:
        raise
    except Exception as exc:   # noqa: BLE001 - a loader bug or a hostile file: refuse it
        raise TppError('robot_model', f'{path}: cannot load robot model: {_one_line(exc)}') \
            from None


def _one_line(exc: BaseException, limit: int = 300) -> str:
    """Return ``Kind: text`` of an unexpected exception on one line of at most ``limit``."""
    text = ' '.join(f'{type(exc).__name__}: {exc}'.split())
    return text if len(text) <= limit else text[:limit - 3] + '...'


class PlannerNode(Node):
    """Plans the time-optimal, torque-limited motion along each path it is sent."""

    def __init__(self, queue_depth: int = QUEUE_DEPTH, **kwargs):
        """Create the node; raises TppError if the start-up parameters or robot model are bad."""
        super().__init__(NODE_NAME, **kwargs)
        #: The robot_description text the robot in force was loaded from (re-loaded when
        #: base_link or tip_link change), and the subscription that brings it.
        self._description: str | None = None
        self._description_sub = None
        try:
            self._declare_parameters()
            self._settings = self._build_settings({})
        except BaseException:
            Node.destroy_node(self)   # nothing of ours to stop yet
            raise
        self._staged: Settings | None = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._commit_parameters)

        self._count = 0
        self._count_lock = threading.Lock()
        self._queue: queue.Queue = queue.Queue(maxsize=queue_depth)
        self._queue_depth = queue_depth
        # Life cycle: the requests not yet answered, and who may still publish. _answer_lock
        # is held while one request's answer is published, so that shutdown and the worker
        # never both answer one, and a plan's three messages go out together.
        self._answer_lock = threading.RLock()
        self._pending: dict[int, _Request] = {}
        self._stopping = False     # no more requests taken; the worker stops
        self._closed = False       # nothing more is published
        self._service_calls = 0    # ~/plan calls not yet answered

        self._create_outputs()
        self._update_description_subscription()
        # Keep all: with a bounded history a publisher faster than this executor (a burst)
        # would have DDS overwrite requests before the node sees them, without any status.
        request_qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                 reliability=ReliabilityPolicy.RELIABLE)
        self._subscription = self.create_subscription(PoseArray, 'control_points',
                                                      self._on_control_points, request_qos)
        # Best effort matches reliable and best-effort publishers alike; only the latest
        # state matters.
        self._joint_state: joint_states.JointStateSample | None = None
        self._last_start_state = joint_states.USED    # so that the first 'none' is logged
        state_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.BEST_EFFORT)
        self._joint_state_sub = self.create_subscription(JointState, 'joint_states',
                                                         self._on_joint_state, state_qos)
        # A ~/plan call waits (as a coroutine) for the worker; in a group of its own, so the
        # subscription keeps taking requests meanwhile, and the guard condition that wakes the
        # executor when the worker has answered is not blocked by the waiting call.
        waiting = ReentrantCallbackGroup()
        self._service = self.create_service(Trigger, '~/plan', self._on_plan_service,
                                            callback_group=waiting)
        self._wake = self.create_guard_condition(lambda: None, callback_group=waiting)
        self._worker = threading.Thread(target=self._work, name='tpp_planner_worker',
                                        daemon=True)
        self._worker.start()
        self._name_checks = 0
        self._name_timer = self.create_timer(_NAME_CHECK_PERIOD, self._check_unique_name)
        s = self._settings
        robot = (f'robot {s.robot.name} ({s.robot_path})' if s.robot is not None
                 else f'no robot yet ({self._waiting_text()})')
        self.get_logger().info(
            f'ready: {robot}, {s.options.grid_points} grid '
            f'intervals, sample period {s.options.sample_period} s; send control points to '
            f'{self._subscription.topic_name} or call {self._service.service_name}; '
            f'trajectories on {self._trajectory_pub.topic_name}')

    # ----------------------------------------------------------------------------- parameters

    def _declare_parameters(self):
        """Declare the parameters of the table (tpp_ros.ros.parameters), overrides checked."""
        parameter_table.declare(self)

    def _build_settings(self, changes: dict) -> Settings:
        """Return validated settings: the current parameters overlaid with ``changes``."""
        values = {name: changes[name] if name in changes else self.get_parameter(name).value
                  for name in parameter_table.NAMES}
        for name, value in values.items():
            parameter_table.check(name, value)
        current = getattr(self, '_settings', None)
        model, robot_path = self._settings_robot(values, changes, current)
        robot = None if model is None else _with_payload_parameters(model, values)
        options = PlanOptions(grid_points=values['grid_points'],
                              sample_period=values['sample_period'],
                              orientation=values['orientation'].strip() or None,
                              approach=values['approach'],
                              start_tolerance=values['start_tolerance']).validated()
        points = conversions.points_from_flat(values['control_points'])
        path_from_points(points)   # 2, 4 or 3n+1 points, not degenerate
        quats = conversions.quaternions_from_flat(values['control_orientations'])
        return Settings(robot=robot, robot_path=str(robot_path), options=options,
                        publish_effort=values['publish_effort'],
                        base_frame=conversions.normalise_frame(values['base_frame']),
                        control_points=points, optimize_path=values['optimize_path'],
                        values=values, model=model, control_orientations=quats)

    def _settings_robot(self, values: dict, changes: dict, current: Settings | None):
        """Return ``(robot, robot_path)`` for the parameter values; raise TppError if bad.

        The robot is re-loaded when robot_model, base_link or tip_link change; with
        ``robot_description`` from the description in force (None: none received yet).
        """
        model = values['robot_model'].strip()
        base = values['base_link'].strip() or None
        tip = values['tip_link'].strip() or None
        reload = current is None or any(name in changes for name in
                                        ('robot_model', 'base_link', 'tip_link'))
        if model == ROBOT_DESCRIPTION:
            if not reload:
                return current.model, ROBOT_DESCRIPTION
            listening = current is not None and current.robot_path == ROBOT_DESCRIPTION
            text = self._description if listening else None
            robot = None if text is None else self._robot_from_description(text, base, tip)
            return robot, ROBOT_DESCRIPTION
        robot_path = resolve_robot_path(values['robot_model'])
        if not reload:
            return current.model, robot_path
        return require_plannable(load_robot_file(robot_path, base, tip)), robot_path

    @staticmethod
    def _robot_from_description(text: str, base_link: str | None, tip_link: str | None):
        """Return the plannable robot of a robot_description text; raise TppError if not.

        Bounded before it is parsed: more than MAX_URDF_BYTES is refused from its length, and
        text that is not XML is refused (never read as the name of a file).
        """
        size = len(text)
        if size <= MAX_URDF_BYTES:
            size = len(text.encode('utf-8', 'replace'))
        if size > MAX_URDF_BYTES:
            raise TppError('robot_model', f'robot_description: too large: {size} bytes or '
                           f'more, at most {MAX_URDF_BYTES}')
        if not text.lstrip().startswith('<'):   # load_robot would take it for a file name
            raise TppError('robot_model', f'robot_description is not URDF text (XML): it '
                           f'starts with {text.lstrip()[:40]!r}')
        try:
            robot = load_robot(text, base_link, tip_link)
        except TppError:
            raise
        except Exception as exc:   # noqa: BLE001 - a loader bug or a hostile text: refuse it
            raise TppError('robot_model', f'robot_description: cannot load robot model: '
                           f'{_one_line(exc)}') from None
        return require_plannable(robot)

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """Refuse a change that would not work, with the reason; the old values stay."""
        changes = {p.name: p.value for p in parameters}
        try:
            self._staged = self._build_settings(changes)
        except Exception as exc:   # noqa: BLE001 - whatever a value causes, refuse it
            self._staged = None
            reason = ' '.join((exc.describe() if isinstance(exc, TppError)
                               else _one_line(exc)).split())
            if not any(name in reason for name in changes):
                reason = f'{", ".join(changes)}: {reason}'
            self.get_logger().warning(f'parameter change refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _commit_parameters(self, parameters):
        """Use the validated settings from the next request on."""
        if self._staged is not None:
            self._settings, self._staged = self._staged, None
            self._update_description_subscription()
            changed = ', '.join(f'{p.name}={p.value!r}' for p in parameters
                                if p.name != 'control_points')
            if any(p.name == 'control_points' for p in parameters):
                changed += (', ' if changed else '') + \
                    f'control_points ({len(self._settings.control_points)} points)'
            self.get_logger().info(f'parameters changed, in force from the next request: '
                                   f'{changed}')

    # ------------------------------------------------------------------------ robot_description

    def _update_description_subscription(self):
        """Subscribe robot_description while robot_model says so, else not."""
        wanted = self._settings.robot_path == ROBOT_DESCRIPTION
        if wanted and self._description_sub is None:
            self._description = None
            self._description_sub = self.create_subscription(
                String, 'robot_description', self._on_robot_description, DESCRIPTION_QOS)
            self.get_logger().info(f'robot_model robot_description: {self._waiting_text()}')
        elif not wanted and self._description_sub is not None:
            self.destroy_subscription(self._description_sub)
            self._description_sub = None
            self._description = None

    def _waiting_text(self) -> str:
        topic = (self._description_sub.topic_name if self._description_sub is not None
                 else self.resolve_topic_name('robot_description'))
        return f'waiting for robot_description on {topic}'

    def _waiting_error(self) -> TppError:
        return TppError('robot_model', f'no robot model yet: {self._waiting_text()} '
                        '(robot_model is robot_description)')

    def _on_robot_description(self, msg: String):
        """Load the URDF received; the robot of the next request on, or logged and ignored."""
        settings = self._settings
        if settings.robot_path != ROBOT_DESCRIPTION:
            return
        values = settings.values
        try:
            robot = self._robot_from_description(msg.data, values['base_link'].strip() or None,
                                                 values['tip_link'].strip() or None)
        except TppError as exc:
            kept = (f'keeping robot {settings.robot.name}' if settings.robot is not None
                    else 'still no robot model')
            self.get_logger().error(f'robot_description refused ({kept}): '
                                    f'{" ".join(exc.describe().split())}')
            return
        try:
            loaded = _with_payload_parameters(robot, values)
        except TppError as exc:
            self.get_logger().error(f'robot_description refused (the payload parameters do '
                                    f'not fit it): {" ".join(exc.describe().split())}')
            return
        self._description = msg.data
        self._settings = dataclasses.replace(settings, robot=loaded, model=robot)
        self.get_logger().info(
            f'robot_description: robot {robot.name} ({robot.dof} joints: '
            f'{", ".join(robot.joint_names)}) in force from the next request')

    # ---------------------------------------------------------------------------------- outputs

    def _create_outputs(self):
        self._trajectory_pub = self.create_publisher(JointTrajectory, 'joint_trajectory', 10)
        self._cycle_time_pub = self.create_publisher(Float64, 'cycle_time', 10)
        # one status per request, also for a burst of refusals: as deep as the queue
        self._status_pub = self.create_publisher(DiagnosticStatus, '~/status', QUEUE_DEPTH)
        # the same status where rqt_robot_monitor and the diagnostic aggregator look
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                      QUEUE_DEPTH)
        # the last plan for RViz: transient local, so that a display opened later gets it
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._path_pub = self.create_publisher(PathMsg, '~/path', latched)
        self._markers_pub = self.create_publisher(MarkerArray, '~/markers', latched)
        #: The status name on /diagnostics, as diagnostic_updater names them ("node: task").
        self.status_name = f'{self.get_fully_qualified_name().lstrip("/")}: planning'

    def _publish_displays(self, request: _Request, plan):
        """Publish the tool path and the markers of a plan on ``~/path`` and ``~/markers``."""
        frame = visualization.display_frame(request.settings.base_frame, request.frame_id)
        trajectory = plan.trajectory
        self._path_pub.publish(visualization.path_msg(trajectory.p, frame,
                                                      trajectory.orientation))
        control_points = getattr(plan.path, 'control_points', None)
        if control_points is None:   # a pose path
            control_points = plan.path.control_poses[:, :3]
        self._markers_pub.publish(visualization.markers_msg(
            control_points, trajectory.p, trajectory.s_dot, frame,
            label=f'{plan.cycle_time:.4f} s'))

    def _publish_status(self, status: DiagnosticStatus):
        """Publish a request's status on ``~/status`` and ``/diagnostics``."""
        self._status_pub.publish(status)
        self._diagnostics_pub.publish(conversions.diagnostic_array(
            status, self.get_clock().now().to_msg()))

    # --------------------------------------------------------------------------------- requests

    def _next_number(self) -> int:
        with self._count_lock:
            self._count += 1
            return self._count

    def _enqueue(self, request: _Request) -> bool:
        """Queue a request; if the queue is full or the node stopping, refuse it (False)."""
        with self._answer_lock:
            if self._stopping:
                self._reject(request, SHUTTING_DOWN, 0.0)
                return False
            try:
                self._queue.put_nowait(request)
                self._pending[request.number] = request
                return True
            except queue.Full:
                pass
        error = TppError('invalid_input', f'{self._queue_depth} requests are already '
                         'waiting: request dropped, send it again later')
        self._reject(request, error, 0.0)
        return False

    def _on_joint_state(self, msg: JointState):
        """Keep the latest joint state (read, bounded and checked now; used when planning)."""
        self._joint_state = joint_states.sample_from_msg(msg, time.monotonic())

    def _start_state(self, settings: Settings) -> joint_states.StartState:
        """Return the start state the latest joint state gives (raises if the arm moves)."""
        return joint_states.start_state(self._joint_state, settings.robot.joint_names,
                                        time.monotonic(),
                                        settings.values['joint_state_timeout'])

    def _on_control_points(self, msg: PoseArray):
        request = _Request(self._next_number(), 'control_points', self._settings,
                           frame_id=conversions.normalise_frame(msg.header.frame_id))
        robot = request.settings.robot
        try:
            if robot is None:
                raise self._waiting_error()
            if robot.dof == 6:   # a pose path: the orientations are the tool's
                request.points = conversions.poses_from_pose_array(msg,
                                                                   request.settings.base_frame)
            else:
                request.points = conversions.points_from_pose_array(msg,
                                                                    request.settings.base_frame)
        except TppError as exc:
            request.error = exc
        self._enqueue(request)

    async def _on_plan_service(self, _request, response):
        """Plan the ``control_points`` parameter; answer when the worker has done so.

        On a 6-joint chain the poses are the control points with ``control_orientations``
        (one quaternion for all, or one per point).
        """
        settings = self._settings
        request = _Request(self._next_number(), '~/plan', settings,
                           points=settings.control_points, reply=Future())
        try:
            if settings.robot is None:
                raise self._waiting_error()
            if settings.robot.dof == 6:
                request.points = conversions.poses_from_parameters(
                    settings.control_points, settings.control_orientations)
        except TppError as exc:
            request.error = exc
        self._service_calls += 1   # the executor thread only
        try:
            if self._enqueue(request):
                response.success, response.message = await request.reply
            elif self._stopping:
                response.success, response.message = False, SHUTDOWN_REPLY
            else:
                response.success = False
                response.message = (f'request dropped: {self._queue_depth} requests already '
                                    'waiting')
        finally:
            self._service_calls -= 1
        return response

    def _work(self):
        """Worker thread: plan the queued requests one after the other.

        Every request gets exactly one status, whatever happens inside: an exception (a bug,
        MemoryError; not KeyboardInterrupt or SystemExit) becomes an ERROR status of kind
        ``internal`` naming the exception type, and the node goes on.
        """
        try:
            while True:
                request = self._queue.get()
                if request is None or self._stopping:
                    return
                start = time.perf_counter()
                try:
                    reply = self._process(request)
                except Exception as exc:   # noqa: BLE001 - a bug or MemoryError: goes on
                    reply = self._internal_failure(request, exc, start)
                self._answer_call(request, reply)
        except _Abandoned:   # shutdown: the request has its answer already
            return

    def _internal_failure(self, request: _Request, exc: Exception, start: float):
        """Answer a request whose planning raised; return the ~/plan reply."""
        error = internal_error(exc)
        try:
            if not self._reject(request, error, (time.perf_counter() - start) * 1e3) \
                    and not self._closed:
                self.get_logger().error(f'request {request.number}: {error.describe()}')
        except Exception:   # noqa: BLE001 - e.g. MemoryError again: the reply still goes
            pass
        return False, error.describe()

    @contextmanager
    def _answering(self, request: _Request):
        """Hold the answer lock while a request's answer is published.

        Yields True for the request's first answer while the node can still publish, else
        False (then publish nothing): so each request is answered once, and a plan's messages
        go out all together or not at all.
        """
        with self._answer_lock:
            first = not request.answered and not self._closed and self.context.ok()
            if first:
                request.answered = True
                self._pending.pop(request.number, None)
            yield first

    def _reject(self, request: _Request, error, plan_ms: float, extra=None) -> bool:
        """Publish a request's ERROR status unless it has its answer; True if published."""
        with self._answering(request) as first:
            if first:
                self._publish_error(request, error, plan_ms, extra)
        return first

    def _answer_call(self, request: _Request, reply):
        """Give a ~/plan call its answer (the first one given) and wake the executor."""
        if request.reply is None:
            return
        with self._answer_lock:
            if request.reply.done():
                return
            request.reply.set_result(reply)
        try:
            self._wake.trigger()
        except Exception:   # noqa: BLE001 - the node is being destroyed
            pass

    def _process(self, request: _Request):
        """Plan one request and publish its outputs; return the service reply."""
        if request.error is not None:
            self._reject(request, request.error, 0.0)
            return False, request.error.describe()
        settings = request.settings
        start = time.perf_counter()
        extra = {}
        try:
            state = self._start_state(settings)
            extra['start_state'] = state.status
            if state.note:
                extra['start_state_note'] = state.note
            # The trapezoid is only for comparison: it is computed after the trajectory is
            # published (below), not on the way to it.
            options = replace(settings.options, conventional=False)
            if state.q is not None:
                options = replace(options, start_configuration=state.q)
            if state.status != self._last_start_state:     # log the changes only
                self._last_start_state = state.status
                self.get_logger().info(
                    'planning from the joint state' if state.q is not None else
                    f'{state.note}: planning on the fastest IK branch')
            optimize = (DesignOptions(free_junctions=settings.values['optimize_junctions'])
                        if settings.optimize_path else None)
            plan, design = plan_request(settings.robot, request.points, options, optimize)
        except TppError as exc:
            extra.setdefault('start_state', joint_states.NONE)
            self._reject(request, exc, (time.perf_counter() - start) * 1e3, extra)
            return False, exc.describe()
        if isinstance(plan, ApproachedPlan):
            extra['approach_time'] = conversions.fixed(plan.approach_time, 4)
            extra['path_time'] = conversions.fixed(plan.path_time, 4)
        plan_ms = (time.perf_counter() - start) * 1e3
        msg = conversions.trajectory_msg(plan.trajectory, settings.publish_effort,
                                         settings.base_frame)
        status = self._ok_status(request, plan, plan_ms, len(msg.points), design, extra)
        with self._answering(request) as first:   # all of them or none (shutting down)
            if first:
                self._trajectory_pub.publish(msg)
                self._cycle_time_pub.publish(conversions.cycle_time_msg(plan.cycle_time))
                self._publish_displays(request, plan)
                if settings.options.conventional:
                    status = self._with_trapezoid(status, request, plan, plan_ms,
                                                  len(msg.points), design, extra)
                self._publish_status(status)
                # Logged under the lock, as an ERROR status is: a shutdown that closes the
                # node right after the answer cannot cut the line off.
                self.get_logger().info(status.message)
        if not first:
            return False, SHUTDOWN_REPLY
        return True, f'cycle time {plan.cycle_time:.6f} s ({len(msg.points)} trajectory points)'

    def _with_trapezoid(self, status, request: _Request, plan, plan_ms: float, points: int,
                        design, extra: dict) -> DiagnosticStatus:
        """Return the status with the conventional trapezoid, computed now (after publishing).

        The trajectory is already out, so whatever goes wrong here the request keeps its
        status: ``status`` (without the trapezoid) is returned then, and the log says why.
        """
        try:
            return self._ok_status(request, with_conventional(plan), plan_ms, points, design,
                                   extra)
        except Exception as exc:   # noqa: BLE001 - for comparison only: the status goes out
            self.get_logger().warning(f'request {request.number}: no conventional trapezoid '
                                      f'({type(exc).__name__}: {exc})')
            return status

    def _ok_status(self, request: _Request, plan, plan_ms: float, points: int, design,
                   extra: dict) -> DiagnosticStatus:
        """Build the OK status of a planned request."""
        settings = request.settings
        status = conversions.ok_status(
            self.status_name, plan.summary(), plan_ms, request.number, request.source,
            points, settings.options.grid_points,
            None if design is None else conversions.design_values(design))
        status.values.extend(KeyValue(key=k, value=str(v)) for k, v in extra.items())
        return status

    def _publish_error(self, request: _Request, error: TppError, plan_ms: float,
                       extra=None):
        status = conversions.error_status(self.status_name, error, plan_ms,
                                          request.number, request.source,
                                          (request.settings.robot.name
                                           if request.settings.robot is not None else ''),
                                          request.settings.options.grid_points)
        status.values.extend(KeyValue(key=k, value=str(v)) for k, v in (extra or {}).items())
        self.get_logger().error(conversions.rejection_text(error, request.number,
                                                           request.source))
        self._publish_status(status)

    # ------------------------------------------------------------------------------ life cycle

    def _check_unique_name(self):
        """Warn (once) if another node in the graph has this node's fully qualified name.

        Two planners with one name both answer every request, and their parameter services
        clash. Looked for a few times after start-up, as discovery takes a while.
        """
        self._name_checks += 1
        name = self.get_fully_qualified_name()
        others = self.get_fully_qualified_node_names().count(name) - 1
        if others > 0:
            self.get_logger().warning(
                f'another node named {name} is running ({others + 1} in the graph): each '
                'request is planned and answered by every one of them; give this one another '
                f'name (--ros-args -r __node:=<name>) or stop the other')
        if others > 0 or self._name_checks >= _NAME_CHECKS:
            self._name_timer.cancel()

    def service_calls_waiting(self) -> int:
        """Return how many ``~/plan`` calls are not answered yet (the executor answers them)."""
        return self._service_calls

    def stop_requests(self) -> int:
        """Take no more requests and answer every request that will not be planned.

        A plan under way may finish and publish within ``_GRACE`` s. Then every request that
        has no answer, queued or in flight, gets an ERROR status "node shutting down" if the
        node can still publish, and a ``~/plan`` call the failure answer (an executor must
        spin for it to go out). Returns how many statuses were published; idempotent.
        """
        with self._answer_lock:
            if self._stopping:
                return 0
            self._stopping = True
            queued = 0
            while True:
                try:
                    queued += self._queue.get_nowait() is not None
                except queue.Empty:
                    break
            self._queue.put_nowait(None)   # the worker stops at its next request
        self._worker.join(_GRACE)
        with self._answer_lock:
            left = sorted(self._pending.values(), key=lambda r: r.number)
        published = sum(self._reject(r, SHUTTING_DOWN, 0.0) for r in left)
        for request in left:
            self._answer_call(request, (False, SHUTDOWN_REPLY))
        _interrupt(self._worker)   # still planning: its outputs would not be published anyway
        if left:
            in_flight = len(left) - queued
            unsent = '' if published == len(left) else \
                f', {len(left) - published} without a status (ROS already shut down)'
            self.get_logger().warning(
                f'shutting down: {len(left)} request(s) not planned ({queued} queued, '
                f'{in_flight} in flight){unsent}')
        if published or self._count:
            deadline = time.monotonic() + _FLUSH_TIMEOUT
            for publisher in (self._trajectory_pub, self._cycle_time_pub, self._status_pub):
                remaining = max(0.0, deadline - time.monotonic())
                publisher.wait_for_all_acked(Duration(seconds=remaining))
        return published

    def destroy_node(self):
        """Stop taking requests, answer the unplanned ones, then destroy the node.

        A plan still running after the grace period has been interrupted (and would publish
        nothing: the node is closed).
        """
        self.stop_requests()
        with self._answer_lock:
            self._closed = True
        return super().destroy_node()


class _StopSignals:
    """SIGINT and SIGTERM ask the main loop to stop; rclpy's handlers are not installed.

    Python runs the handler in the main thread as soon as it is back from the executor's wait,
    which :func:`main` bounds with a timeout; the context stays valid, so shutdown can still
    publish. Installed only from the main thread (signal handlers can be set nowhere else).
    """

    def __init__(self):
        self.received: int | None = None
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, _frame):
        self.received = signum

    def restore(self):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class _StartUpError(Exception):
    """A start-up problem found by :func:`main` itself; its text is the whole message."""


def _start_error_text(exc: BaseException) -> str:
    """Return a start-up problem as one line (rcl's source locations left out)."""
    if isinstance(exc, _StartUpError):
        text = str(exc)
    elif isinstance(exc, TppError):
        text = exc.describe()
    elif isinstance(exc, ParameterException):   # e.g. a params file with the wrong type
        text = f'bad parameter: {exc}'
    elif type(exc).__name__ == 'RCLError':      # rcl_init: arguments, params file, domain id
        text = re.sub(r',? at [^ ,]+:\d+', '', str(exc))
    else:
        text = f'{type(exc).__name__}: {exc}'
    return ' '.join(text.split())


def _check_domain_id():
    """Refuse a ROS_DOMAIN_ID the DDS port mapping cannot hold (Fast DDS would exit)."""
    value = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if value.isdigit() and int(value) > 232 and \
            'zenoh' not in os.environ.get('RMW_IMPLEMENTATION', ''):
        raise _StartUpError(f'ROS_DOMAIN_ID {value} is above 232, the largest DDS domain id')


def _init_quietly(args):
    """``rclpy.init`` without rclpy's signal handlers, and without rcl's own error line.

    rcl logs "Failed to parse global arguments" before it raises; the exception says more,
    and :func:`main` prints it as the one line. The ``rcl`` logger is quiet during init only
    (unless the arguments set its level).
    """
    fatal = rclpy.logging.LoggingSeverity.FATAL
    saved = rclpy.logging.get_logger_level('rcl')
    rclpy.logging.set_logger_level('rcl', fatal)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    finally:
        if rclpy.logging.get_logger_level('rcl') == fatal:
            rclpy.logging.set_logger_level('rcl', saved)


def main(args=None, watchdog: bool = False) -> int:
    """Entry point of ``planner``: spin until SIGINT or SIGTERM; returns the exit code.

    A start-up problem (arguments, params file, parameter, robot model, ROS) is one line on
    stderr and exit code 1; a stop by signal exits 0 after an orderly shutdown (with
    ``watchdog``, the process's own entry point :func:`run`, bounded by _SHUTDOWN_LIMIT s).
    """
    stop = _StopSignals()
    try:
        return _run(args, stop, watchdog)
    finally:
        stop.restore()


def _run(args, stop: _StopSignals, watchdog: bool) -> int:
    node = None
    try:
        _check_domain_id()
        _init_quietly(args)
        node = PlannerNode()
    except Exception as exc:   # noqa: BLE001 - any start-up problem: one line, exit 1
        print(f'{NODE_NAME}: cannot start: {_start_error_text(exc)}', file=sys.stderr,
              flush=True)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while stop.received is None and rclpy.ok():
            executor.spin_once(timeout_sec=_SPIN_PERIOD)
    except ExternalShutdownException:
        pass
    if stop.received is not None:
        node.get_logger().info(f'{signal.Signals(stop.received).name} received: shutting '
                               'down')
        if watchdog:   # the process's own entry point (run): never in a test's process
            _start_watchdog()
    answering = node.service_calls_waiting()
    node.stop_requests()
    deadline = time.monotonic() + _FLUSH_TIMEOUT
    while node.service_calls_waiting() and rclpy.ok() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if answering:
        # A service response is written by DDS after the call returns: keep the service for a
        # moment so that its writer is not destroyed with the answer still unsent.
        linger = time.monotonic() + _ANSWER_LINGER
        while rclpy.ok() and time.monotonic() < linger:
            executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    try:   # delete the DDS participant now, not in the interpreter's teardown
        rclpy.get_default_context().destroy()
    except Exception:   # noqa: BLE001 - still in use: the teardown deletes it
        pass
    return 0


def _start_watchdog():
    """Bound the orderly shutdown: past _SHUTDOWN_LIMIT s the process leaves with code 0.

    Everything the node can answer is answered within about a second (see
    :meth:`PlannerNode.stop_requests`); in rare runs on a loaded machine a DDS or rclpy call
    of the teardown has been seen to block for many seconds. A stop signal must still stop
    the process promptly (systemd and ``docker stop`` kill it otherwise), so a daemon thread
    ends it then, with one line on stderr.
    """
    def expire():
        time.sleep(_SHUTDOWN_LIMIT)
        try:
            sys.stderr.write(f'{NODE_NAME}: shutdown did not finish within {_SHUTDOWN_LIMIT} s: '
                             'exiting\n')
            sys.stderr.flush()
        finally:
            os._exit(0)

    threading.Thread(target=expire, name='tpp_planner_shutdown_watchdog', daemon=True).start()


def run():
    """Console entry point (``planner``, ``python -m tpp_ros.ros.node``): :func:`main`, exit.

    When :func:`main` returns, all that matters is done: ROS shut down, the DDS participant
    deleted, the log written. The interpreter's own teardown (freeing numpy, scipy and rclpy
    state) takes seconds on a loaded machine, so the process leaves at once instead.
    """
    code = main(watchdog=True)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        ctypes.CDLL(None).fflush(None)   # C stdio buffers (rcutils' console output)
    except Exception:   # noqa: BLE001 - nothing to flush
        pass
    os._exit(code)


if __name__ == '__main__':
    run()
