"""The installed ``planner`` stopped by SIGTERM or SIGINT at random moments.

Each start is one process in a namespace of its own (``/sig<i>``), all on one random
ROS_DOMAIN_ID with localhost discovery, several at once. The signal comes at a random moment of
a random scenario: idle, right after a request, in the middle of a long plan (grid 100000),
or while the worker is busy optimising a path with a ``~/plan`` call queued. Every start must
exit within ``EXIT_LIMIT`` s with code 0 and no traceback, and nothing may be half-published:
each OK status comes with its trajectory and cycle time, and each request the node took gets
exactly one status (planned, or ERROR "node shutting down"), a ``~/plan`` call its answer.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
import os
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
from test_node_process import Process, ros2_run_path, ros_environment_set

from tpp_ros import paper
from tpp_ros.ros import conversions
from tpp_ros.ros.example_client import PlannerClient

#: Starts per test run, and how many run at once.
STARTS = int(os.environ.get('TPP_SIGNAL_STARTS', '32'))
PARALLEL = 8
#: Every start must have exited this long after its signal, s.
EXIT_LIMIT = 3.0
#: Start-up and discovery on a machine shared with other work, s.
READY_TIMEOUT = 30.0
SCENARIOS = ('idle', 'after_request', 'mid_plan', 'busy_queued')
# rclpy's message type support imports lark, which imports the deprecated sre_parse.
pytestmark = pytest.mark.filterwarnings('ignore:module .sre_:DeprecationWarning')


@pytest.fixture(scope='module')
def planner_exe():
    """``ros2 run tpp_ros planner`` with the venv on AMENT_PREFIX_PATH (pip install)."""
    return ros2_run_path('tpp_ros', 'planner', [sys.prefix])


@pytest.fixture(scope='module')
def env():
    """One random domain for the module, set in this process too (for the clients)."""
    with ros_environment_set() as env:
        yield env


@pytest.fixture(scope='module')
def spun(env):
    """Give a context and an executor thread that spins every client node added to it."""
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    clients = []   # destroyed once the executor has stopped: not while it waits on them
    yield context, executor, clients
    executor.shutdown()
    thread.join(5.0)
    for client in clients:
        client.destroy_node()
    rclpy.try_shutdown(context=context)


@dataclass
class Outcome:
    index: int
    scenario: str
    signal: str
    delay: float
    sent: int = 0
    code: int | None = None
    exit_s: float | None = None
    signalled_at: float | None = None
    problems: list = field(default_factory=list)


def _arguments(scenario: str, namespace: str) -> list:
    args = ['--ros-args', '-r', f'__ns:={namespace}']
    if scenario == 'mid_plan':
        args += ['-p', 'grid_points:=100000']
    elif scenario == 'busy_queued':
        args += ['-p', 'optimize_path:=true', '-p', 'grid_points:=2000']
    return args


def _consistent(client, sent: int, matched: bool = True) -> bool:
    """Return True if what the client received is whole (trajectory, cycle time, status).

    ``matched=False`` (a request sent right after discovery): the planner publishes the three
    together, but each of its writers matches this client's readers on its own time, so a
    status may arrive without the trajectory of a writer not matched yet; then only a
    trajectory without its cycle time or status counts as half-published.
    """
    ok = sum(conversions.status_is_ok(s) for _, s in client.statuses)
    trajectories, cycle_times = len(client.trajectories), len(client.cycle_times)
    whole = ok == trajectories == cycle_times if matched else \
        trajectories == cycle_times <= ok
    return whole and len(client.statuses) <= sent


def taken(client):
    """Wait until the planner's reader has acknowledged the control points sent.

    Polled: a blocking ``wait_for_all_acked`` holds the GIL, stalling the other starts.
    """
    now = Duration(seconds=0)
    assert client.wait_until(lambda: client._points_pub.wait_for_all_acked(now), READY_TIMEOUT)


def run_one(index, exe, env, spun, folder: Path, rng: random.Random) -> Outcome:
    """Start a planner, bring it into a scenario, signal it, and check how it ended."""
    context, executor, clients = spun
    scenario = rng.choice(SCENARIOS)
    sig = rng.choice([signal.SIGTERM, signal.SIGINT])
    delay = {'idle': rng.uniform(0.0, 1.0), 'after_request': rng.uniform(0.0, 0.05),
             'mid_plan': rng.uniform(0.3, 1.5), 'busy_queued': rng.uniform(0.5, 2.0)}[scenario]
    outcome = Outcome(index, scenario, sig.name, round(delay, 3))
    namespace = f'/sig{index}'
    folder.mkdir()
    proc = Process([exe] + _arguments(scenario, namespace), env, folder)
    client = PlannerClient(planner=f'{namespace}/tpp_planner', node_name=f'sig_client{index}',
                           namespace=namespace, own_executor=False, context=context)
    clients.append(client)
    executor.add_node(client)
    try:
        if not proc.wait_for_output('ready', READY_TIMEOUT):
            outcome.problems.append(f'not ready:\n{proc.output()}')
            return outcome
        if scenario != 'idle' and not client.wait_for_planner(READY_TIMEOUT):
            outcome.problems.append('planner not discovered')
            return outcome
        outcome.sent = {'idle': 0, 'after_request': 1, 'mid_plan': 1, 'busy_queued': 2}[scenario]
        call = None
        if scenario == 'busy_queued':   # one request on the topic, one ~/plan call queued
            client.send(paper.CONTROL_POINTS)
            taken(client)
            if not client.wait_until(client._plan_client.service_is_ready, READY_TIMEOUT):
                outcome.problems.append('~/plan not discovered')
                return outcome
            call = client._plan_client.call_async(Trigger.Request())
        elif outcome.sent:
            client.send(paper.CONTROL_POINTS)
            if scenario == 'mid_plan':
                taken(client)
        time.sleep(delay)   # the random moment itself: nothing to wait for
        proc.popen.send_signal(sig)
        signalled = time.monotonic()
        outcome.signalled_at = time.time()
        try:
            outcome.code = proc.popen.wait(EXIT_LIMIT + 7.0)
        except subprocess.TimeoutExpired:
            proc.popen.kill()
            outcome.code = proc.popen.wait()
        outcome.exit_s = round(time.monotonic() - signalled, 3)
        text = proc.err.read_text()
        if outcome.code != 0:
            outcome.problems.append(f'exit code {outcome.code}')
        if outcome.exit_s > EXIT_LIMIT:
            outcome.problems.append(f'exited {outcome.exit_s} s after {sig.name}')
        if 'Traceback' in text:
            outcome.problems.append('traceback on stderr')
        # what it published was acknowledged before it exited: only taking it is left
        matched = scenario != 'after_request'
        client.wait_until(lambda: _consistent(client, outcome.sent, matched), 2.0)
        if not _consistent(client, outcome.sent, matched):
            outcome.problems.append(
                f'half-published: {len(client.trajectories)} trajectories, '
                f'{len(client.cycle_times)} cycle times, statuses '
                f'{[s.message for _, s in client.statuses]}')
        # Each request the planner took (it logs one line per answer) has its status here:
        # checked where the answer comes long after discovery. Right after a request, the
        # planner's publishers may not have matched this client yet (discovery is not
        # symmetric in time), so a status may be lost without the planner's fault.
        log = proc.output()
        answered = len(re.findall(r'\]: request \d+ \(', log))
        plan_answered = '(~/plan)' in log
        client.wait_until(lambda: len(client.statuses) >= answered, 2.0)
        if scenario in ('mid_plan', 'busy_queued') and len(client.statuses) != answered:
            outcome.problems.append(f'{len(client.statuses)} statuses received, {answered} '
                                    'answered in the log')
        if call is not None and plan_answered:   # answered before the planner left
            client.wait_until(call.done, 2.0)
            if not call.done():
                outcome.problems.append('the ~/plan call got no answer')
            elif not call.result().success and \
                    'node shutting down' not in call.result().message:
                outcome.problems.append(f'~/plan answer: {call.result().message}')
        if scenario == 'mid_plan' and answered != 1:   # taken, so answered
            outcome.problems.append(f'{answered} answers to 1 request taken')
        if outcome.problems:
            outcome.problems.append(f'signalled at {outcome.signalled_at:.3f}, output:\n'
                                    f'{proc.output()}')
        return outcome
    finally:
        if proc.popen.poll() is None:
            proc.popen.kill()
            proc.popen.wait()
        executor.remove_node(client)


def test_sigterm_and_sigint_at_random_moments(planner_exe, env, spun, tmp_path):
    seed = int(os.environ.get('TPP_SIGNAL_SEED', random.randrange(1 << 30)))
    master = random.Random(seed)
    seeds = [master.randrange(1 << 30) for _ in range(STARTS)]
    with ThreadPoolExecutor(PARALLEL) as pool:
        outcomes = list(pool.map(
            lambda i: run_one(i, planner_exe, env, spun, tmp_path / f'start{i}',
                              random.Random(seeds[i])), range(STARTS)))
    failed = [o for o in outcomes if o.problems]
    times = [o.exit_s for o in outcomes if o.exit_s is not None]
    summary = (f'seed {seed}: {STARTS} starts, {len(failed)} failures, max exit '
               f'{max(times, default=float("nan")):.2f} s; scenarios '
               f'{ {s: sum(o.scenario == s for o in outcomes) for s in SCENARIOS} }')
    print(summary)
    assert not failed, summary + '\n' + '\n\n'.join(
        f'start {o.index} ({o.scenario}, {o.signal} after {o.delay} s):\n' +
        '\n'.join(o.problems) for o in failed[:3])
