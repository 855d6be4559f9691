"""The installed ``planner`` executable as a separate process, talked to over DDS.

The executable is found as ``ros2 run tpp_ros planner`` finds it: through the ament index
(``AMENT_PREFIX_PATH`` = the venv), in ``<prefix>/lib/tpp_ros``. Each run uses a random
ROS_DOMAIN_ID with discovery limited to localhost, and the package's Fast DDS profile for
quick discovery. Processes are stopped with SIGINT or SIGTERM and must exit 0 without a
traceback.
"""

import contextlib
import os
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from trajectory_checks import assert_valid_trajectory
import yaml

from tpp_ros import paper
from tpp_ros.planner import plan_path
from tpp_ros.resources import default_robot_path
from tpp_ros.robot import load_robot
from tpp_ros.ros.example_client import PlannerClient

ROOT = Path(__file__).resolve().parent.parent
PROFILE = ROOT / 'config' / 'fastdds_discovery.xml'
GOOD = paper.CONTROL_POINTS
JOINTS = ['joint_1', 'joint_2', 'joint_3']
DISCOVERY_TIMEOUT = 20.0
# rclpy's message type support imports lark, which imports the deprecated sre_parse.
pytestmark = pytest.mark.filterwarnings('ignore:module .sre_:DeprecationWarning')


def ros2_run_path(package: str, executable: str, prefixes) -> Path:
    """Find an executable the way ``ros2 run`` does (ros2pkg get_executable_paths)."""
    from ament_index_python.packages import get_package_prefix

    saved = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(str(p) for p in prefixes)
    try:
        prefix = get_package_prefix(package)
    finally:
        if saved is None:
            os.environ.pop('AMENT_PREFIX_PATH')
        else:
            os.environ['AMENT_PREFIX_PATH'] = saved
    base = Path(prefix) / 'lib' / package
    found = [p for p in sorted(base.rglob('*')) if p.is_file() and os.access(p, os.X_OK)]
    matches = [p for p in found if p.name == executable]
    assert matches, f'no executable {executable!r} in {base} (found {found})'
    return matches[0]


def ros_environment() -> dict:
    """Environment of a test run: random domain, localhost discovery, quick announcements."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.randint(1, 232))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    return env


@contextlib.contextmanager
def ros_environment_set():
    """Give a :func:`ros_environment`, also set in this process (its clients); restore after."""
    env = ros_environment()
    keys = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTRTPS_DEFAULT_PROFILES_FILE')
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: env[k] for k in keys})
    try:
        yield env
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class Process:
    """A started executable; its output goes to files (no pipe to fill)."""

    def __init__(self, command, env, folder: Path, name='planner'):
        self.out = folder / f'{name}.out'
        self.err = folder / f'{name}.err'
        with open(self.out, 'w') as out, open(self.err, 'w') as err:
            self.popen = subprocess.Popen([str(c) for c in command], env=env, stdout=out,
                                          stderr=err, stdin=subprocess.DEVNULL, cwd=folder)

    def output(self) -> str:
        return self.out.read_text() + self.err.read_text()

    def wait_for_output(self, text: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.popen.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
                pytest.fail(f'did not exit {timeout} s after {sig!r}:\n{self.output()}')
        return self.popen.returncode

    def assert_clean_exit(self, code):
        text = self.output()
        assert code == 0, f'exit code {code}:\n{text}'
        assert 'Traceback' not in text, text


@pytest.fixture(scope='module')
def env():
    """Set the environment for this module's processes, also in this test process."""
    with ros_environment_set() as env:
        yield env


@pytest.fixture(scope='module')
def context(env):
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture(scope='module')
def planner_exe():
    """``ros2 run tpp_ros planner`` with the venv on AMENT_PREFIX_PATH (pip install)."""
    path = ros2_run_path('tpp_ros', 'planner', [sys.prefix])
    assert path == Path(sys.prefix) / 'lib' / 'tpp_ros' / 'planner'
    return path


def connect(context, name, **kwargs):
    client = PlannerClient(node_name=name, context=context, **kwargs)
    started = time.monotonic()
    assert client.wait_for_planner(DISCOVERY_TIMEOUT), 'the planner was not discovered'
    return client, time.monotonic() - started


def test_installed_planner_over_dds_then_sigint(planner_exe, env, context, tmp_path):
    params = ROOT / 'config' / 'planner.yaml'
    proc = Process([planner_exe, '--ros-args', '--params-file', params], env, tmp_path)
    client = None
    try:
        client, _ = connect(context, 'tpp_process_client')
        reply = client.request(GOOD, timeout=10.0)
        assert reply is not None and reply.ok, proc.output()
        assert_valid_trajectory(reply.trajectory, expected_joints=JOINTS)
        expected = plan_path(load_robot(default_robot_path()), GOOD)
        # rel 1e-6, not exact: the installed copy may lag the checkout outside `make test`
        assert reply.cycle_time == pytest.approx(expected.cycle_time, rel=1e-6)
        assert float(reply.values['cycle_time']) == pytest.approx(reply.cycle_time, abs=5e-5)

        bad = client.request([[0.9, 0.0, 0.0], [0.95, 0.0, 0.0]], timeout=10.0)
        assert bad is not None and not bad.ok and bad.trajectory is None
        assert client.request(GOOD, timeout=10.0).ok

        response = client.call_plan(10.0)
        assert response is not None and response.success, proc.output()
        assert f'{reply.cycle_time:.6f}' in response.message

        # the example client executable, found like `ros2 run tpp_ros example_client`
        example = ros2_run_path('tpp_ros', 'example_client', [sys.prefix])
        run = subprocess.run([str(example), '--timeout', '20'], env=env, capture_output=True,
                             text=True, timeout=60)
        assert run.returncode == 0, run.stdout + run.stderr
        assert re.search(r'cycle time +%.4f s' % expected.cycle_time, run.stdout), run.stdout
        assert re.search(r'conventional cycle time +%.4f s' % expected.conventional_cycle_time,
                         run.stdout), run.stdout
        assert 'final joint positions' in run.stdout
    finally:
        if client is not None:
            client.destroy_node()
        code = proc.stop(signal.SIGINT)
    proc.assert_clean_exit(code)
    log = proc.output()
    assert 'ready' in log and 'request 1 (control_points)' in log and 'rejected' in log


def test_remapped_output_and_sigterm(planner_exe, env, context, tmp_path):
    """Remap the trajectory onto a controller's topic; SIGTERM stops the node cleanly."""
    topic = '/joint_trajectory_controller/joint_trajectory'
    proc = Process([planner_exe, '--ros-args', '-r', f'joint_trajectory:={topic}'], env,
                   tmp_path)
    client = None
    try:
        client, _ = connect(context, 'tpp_remap_client',
                            cli_args=['--ros-args', '-r', f'joint_trajectory:={topic}'])
        assert client.topics['JointTrajectory'] == topic
        reply = client.request(GOOD, timeout=10.0)
        assert reply is not None and reply.ok and reply.trajectory is not None, proc.output()
        assert_valid_trajectory(reply.trajectory, expected_joints=JOINTS)
    finally:
        if client is not None:
            client.destroy_node()
        code = proc.stop(signal.SIGTERM)
    proc.assert_clean_exit(code)
    assert f'trajectories on {topic}' in proc.output()


def test_malformed_robot_yaml_ends_the_process_with_a_message(planner_exe, env, tmp_path):
    data = yaml.safe_load(default_robot_path().read_text())
    del data['joints'][1]['dh']['a']
    bad = tmp_path / 'malformed.yaml'
    bad.write_text(yaml.safe_dump(data))
    proc = Process([planner_exe, '--ros-args', '-p', f'robot_model:={bad}'], env, tmp_path)
    code = proc.popen.wait(30.0)
    text = proc.output()
    assert code != 0
    assert "key 'joints[1].dh.a' is missing" in text and 'cannot start' in text
    assert 'Traceback' not in text


def test_parameter_of_the_wrong_type_at_start_up(planner_exe, env, tmp_path):
    proc = Process([planner_exe, '--ros-args', '-p', 'grid_points:=many'], env, tmp_path)
    code = proc.popen.wait(30.0)
    text = proc.output()
    assert code != 0 and 'grid_points' in text and 'Traceback' not in text


def test_demo_runs_the_main_job(env, tmp_path):
    """``python -m tpp_ros.ros.demo``: planner started, example sent, answer printed, stop."""
    proc = Process([sys.executable, '-m', 'tpp_ros.ros.demo'], env, tmp_path, name='demo')
    code = proc.popen.wait(60.0)
    text = proc.output()
    assert code == 0, text
    for pattern in (r'trajectory points +\d+ \(joints joint_1, joint_2, joint_3\)',
                    r'cycle time +0\.\d+ s', r'conventional cycle time +0\.\d+ s',
                    r'final joint positions +joint_1 -?\d\.\d+ rad',
                    'planner stopped with SIGINT, exit code 0'):
        assert re.search(pattern, text), text
    assert 'Traceback' not in text


def test_every_start_up_problem_is_one_line_and_exit_code_1(planner_exe, env, tmp_path):
    """Bad arguments, params files, parameters, robot files and ROS settings at start-up.

    All started at once (each is a process start); each must end with exit code 1 and exactly
    one line on stderr, naming the problem, without a traceback.
    """
    wrong_type = tmp_path / 'wrong_type.yaml'
    wrong_type.write_text('tpp_planner:\n  ros__parameters:\n    grid_points: "many"\n')
    bad_syntax = tmp_path / 'bad_syntax.yaml'
    bad_syntax.write_text('tpp_planner:\n  ros__parameters:\n    grid_points: [1, 2\n')
    robot = yaml.safe_load(default_robot_path().read_text())
    del robot['joints'][1]['dh']['a']
    bad_robot = tmp_path / 'bad_robot.yaml'
    bad_robot.write_text(yaml.safe_dump(robot))
    cases = {   # name: (arguments, environment changes, words the line must hold)
        'missing params file': (['--params-file', '/nonexistent.yaml'], {},
                                "Couldn't parse params file"),
        'params file, wrong type': (['--params-file', wrong_type], {}, 'grid_points'),
        'params file, bad YAML': (['--params-file', bad_syntax], {},
                                  "Couldn't parse params file"),
        'parameter, wrong type': (['-p', 'grid_points:=many'], {},
                                  'grid_points must be an integer'),
        'parameter out of range': (['-p', 'grid_points:=5'], {}, 'grid_points must be in'),
        'bad robot file': (['-p', f'robot_model:={bad_robot}'], {},
                           "key 'joints[1].dh.a' is missing"),
        'missing robot file': (['-p', 'robot_model:=/nonexistent/robot.yaml'], {},
                               '/nonexistent/robot.yaml'),
        'bad remap (rcl init)': (['-r'], {}, "Couldn't parse trailing -r flag"),
        'bad log level (rcl init)': (['--log-level', 'bogus'], {}, "Couldn't parse log level"),
        'domain id not a number': ([], {'ROS_DOMAIN_ID': 'abc'}, 'ROS_DOMAIN_ID'),
        'domain id too high': ([], {'ROS_DOMAIN_ID': '300'}, 'ROS_DOMAIN_ID 300 is above 232'),
    }
    procs = {}
    for index, (name, (args, changes, _)) in enumerate(cases.items()):
        folder = tmp_path / f'case{index}'
        folder.mkdir()
        procs[name] = Process([planner_exe, '--ros-args'] + args, {**env, **changes}, folder)
    problems = []
    for name, proc in procs.items():
        code = proc.popen.wait(60.0)
        lines = [line for line in proc.err.read_text().splitlines() if line.strip()]
        words = cases[name][2]
        if code != 1 or len(lines) != 1 or not lines[0].startswith('tpp_planner: cannot start: ') \
                or words not in lines[0]:
            problems.append(f'{name}: exit code {code}, stderr:\n' + '\n'.join(lines))
    assert not problems, '\n\n'.join(problems)
