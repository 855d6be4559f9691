"""A full 6-DOF plan on a URDF arm against toppra fed Pinocchio's dynamics; prints a table.

    .venv/bin/pip install -r requirements-bench.txt     # toppra (make bench does it)
    .venv/bin/python benchmarks/bench_urdf_plan.py [--repeat 20] [--grid 1000]

The problem: the UR5e of config/ur5e.urdf, a cubic pose Bezier (position Bezier, spherical
Bezier orientation; the control poses are the FK of four configurations, as in
test/test_urdf_plan.py), torque and velocity limits from the URDF, rest to rest, N = 1000.

Ours is the whole ``plan_path``: task path, IK along the path (closed-form branches), q', q''
(6x6 Jacobian), m, b, g, the phase plane with refinement and sampling at 10 ms; the stages are
reported as the planner times them. It is timed three ways, each as a new request (the plan
cache empty, the kinematics' values of the last task forgotten: a repeated request would reuse
them; the robot model is loaded once, as the node does):

- ``from joint state``: ``start_configuration`` at the path start, as the node plans with
  ``joint_states``: the branch the arm is on is found among all IK branches, then planned;
- ``branch given``: ``branch=`` the same branch by name;
- ``auto``: no state known: every IK branch ranked on a coarse grid, the fastest planned (see
  planner.plan_path).

toppra gets the same joint path (our ``JointPath.evaluate`` on the same grid, no spline) and
Pinocchio's RNEA (``pin.rnea`` per state, toppra's ``JointTorqueConstraint`` interface) plus
its joint velocity constraint, solved with ``seidel``; its time counts its setup (path object,
constraint coefficients) and solve, not our joint path: it is the time of one joint path, as
ours from the joint state or with the branch given. Times are medians of repeated runs in this
process, ms (best beside them: the figure least disturbed by other jobs on shared cores); the
four runs alternate in a random order per repeat, and the median of the per-repeat ratios to
toppra is printed too.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_plan import machine_description  # noqa: E402
from bench_toppra import JointPathForToppra  # noqa: E402
from tpp_ros import plan_cache  # noqa: E402
from tpp_ros.joint_path import JointPath  # noqa: E402
from tpp_ros.planner import plan_path, PlanOptions  # noqa: E402
from tpp_ros.reference.lp_solver import profile_time  # noqa: E402
from tpp_ros.robot.model import load_robot  # noqa: E402
from tpp_ros.task_path import pose_path_from_poses  # noqa: E402
from tpp_ros.tools.drives_report import ur5e_poses  # noqa: E402

try:
    import pinocchio as pin
    import toppra
    import toppra.algorithm
    import toppra.constraint
except ImportError:
    raise SystemExit('bench_urdf_plan: needs toppra and pinocchio: .venv/bin/pip install -r '
                     'requirements-bench.txt') from None

URDF = ROOT / 'config' / 'ur5e.urdf'


def ours(robot, poses, grid, **options):
    """One full plan as a first request; returns (plan, total ms).

    The plan cache is emptied and the kinematics forget their last task (they keep its
    closed-form solutions, frames and velocity terms, which only a repeated request reuses).
    """
    robot.kinematics.forget()
    plan_cache.clear()
    start = time.perf_counter()
    plan = plan_path(robot, poses, PlanOptions(grid_points=grid, conventional=False,
                                               **options))
    return plan, (time.perf_counter() - start) * 1e3


def toppra_plan(robot, joint_path, s, length):
    """Return (cycle time, setup ms, solve ms) of toppra with Pinocchio's RNEA."""
    model = pin.buildModelFromXML(URDF.read_text())
    data = model.createData()
    order = [robot.joint_names.index(model.names[j]) for j in range(1, model.njoints)]
    back = np.argsort(order)

    def inv_dyn(q, qd, qdd):
        return pin.rnea(model, data, q[order], qd[order], qdd[order])[back]

    start = time.perf_counter()
    tpath = JointPathForToppra(joint_path, length)
    torque = toppra.constraint.JointTorqueConstraint(
        inv_dyn, np.stack((robot.torque_min, robot.torque_max), axis=1), np.zeros(robot.dof))
    velocity = toppra.constraint.JointVelocityConstraint(
        np.stack((-robot.velocity_max, robot.velocity_max), axis=1))
    algo = toppra.algorithm.TOPPRA([torque, velocity], tpath, gridpoints=s,
                                   solver_wrapper='seidel')
    setup = time.perf_counter()
    _, sd, _, _ = algo.compute_parameterization(0.0, 0.0, return_data=True)
    done = time.perf_counter()
    if sd is None:
        raise SystemExit('bench_urdf_plan: toppra found no parameterisation')
    return profile_time(s, sd ** 2), (setup - start) * 1e3, (done - setup) * 1e3


def main(argv=None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=20)
    parser.add_argument('--grid', type=int, default=1000)
    args = parser.parse_args(argv)
    robot = load_robot(URDF)
    poses = ur5e_poses(robot)
    plan, _ = ours(robot, poses, args.grid)            # warm-up, and the branch toppra gets
    branch = plan.joint_path.branch
    modes = {'from joint state': {'start_configuration': tuple(plan.trajectory.q[0])},
             'branch given': {'branch': branch},
             'auto': {}}
    for options in modes.values():
        ours(robot, poses, args.grid, **options)                          # warm-up
    path = pose_path_from_poses(poses)
    grid = path.grid(args.grid)
    joint_path, _ = JointPath.build(robot, path, grid.s, branch=branch, piece=grid.piece)
    toppra_plan(robot, joint_path, grid.s, path.length)            # warm-up
    # Paired and interleaved, in a random order per repeat: the VM's speed wanders by up to
    # 2x within minutes, so the per-repeat ratio is the steady figure.
    rng = np.random.default_rng(12)
    totals = {mode: [] for mode in modes}
    stages = {mode: {} for mode in modes}
    cycle_times = {}
    runs = []
    for _ in range(args.repeat):
        for which in rng.permutation(len(modes) + 1):
            if which == len(modes):
                runs.append(toppra_plan(robot, joint_path, grid.s, path.length))
                continue
            mode = list(modes)[which]
            plan, total = ours(robot, poses, args.grid, **modes[mode])
            totals[mode].append(total)
            cycle_times[mode] = (plan.cycle_time, plan.joint_path.branch)
            for key, value in plan.timings.items():
                stages[mode].setdefault(key, []).append(value)
    tp = np.array([r[1] + r[2] for r in runs])
    print(f'machine: {machine_description()}, numpy {np.__version__}, pinocchio '
          f'{pin.__version__}, toppra (seidel)')
    print(f'problem: UR5e (config/ur5e.urdf), cubic pose Bezier, length {path.length:.4f} m, '
          f'N = {args.grid}, torque + velocity limits, rest to rest; ms, {args.repeat} '
          'repeats\n')
    print(f'{"":38s}{"median":>8s} {"best":>8s} {"/ toppra":>9s}')
    for mode in modes:
        ratio = np.median(np.array(totals[mode]) / tp)
        print(f'ours, {mode:32s}{np.median(totals[mode]):8.2f} {min(totals[mode]):8.2f} '
              f'{ratio:9.3f}')
        for key, values in stages[mode].items():
            print(f'    {key:34s}{np.median(values):8.2f} {min(values):8.2f}')
    print(f'{"toppra + Pinocchio":38s}{np.median(tp):8.2f} {tp.min():8.2f}    '
          f'(setup {np.median([r[1] for r in runs]):.2f}, solve '
          f'{np.median([r[2] for r in runs]):.2f})')
    print('("/ toppra": the median of the per-repeat ratios of ours to toppra + Pinocchio)')
    print('\ncycle time (s): ' + ', '.join(f'{mode} {t:.6f} ({name})'
                                           for mode, (t, name) in cycle_times.items())
          + f'; toppra {runs[-1][0]:.6f}; {plan.nodes.node_count} nodes')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
