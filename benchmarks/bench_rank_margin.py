"""How far a ranking time is from the branch's plan: the measurement behind ``auto``'s margins.

    .venv/bin/python benchmarks/bench_rank_margin.py [--paths 150] [--grids 25 50 100]

``auto`` (tpp_ros.planner) ranks the IK branches on a coarse grid (``RANK_GRID_POINTS``
intervals, ``branch_ranking.ranking_grid``) and leaves out a branch whose ranking time,
shrunk by its margin max(RANK_MARGIN_MIN, RANK_ERROR_GAIN x its largest row error), still
exceeds a planned branch's time. That is sound only where a ranking time never exceeds the
branch's time on the requested grid by more than its margin. This script measures it on
random paths: pose Beziers of the UR5e and of the 6-joint PUMA 560 URDF (the control poses of
bent joint-space curves between random configurations around a nominal pair,
``tools/drives_report.bent_curve_poses``) and lines and Beziers of the 3-joint PUMA (random
points in a box): for every branch that plans, its ranking time on each
ranking grid against its plan on 1000 intervals (refined as any plan). It prints, per
robot and ranking grid, the largest overestimate as a fraction of its margin (must stay well
below 1) and how often ``auto`` with that ranking grid did not return the fastest branch.
Also the early stop's measure (``STOP_ERROR_GAIN``): the unrefined time on the requested grid
against the refined plan, for the branches that refine.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tpp_ros import plan_cache, planner  # noqa: E402
from tpp_ros.branch_ranking import ranking_grid  # noqa: E402
from tpp_ros.errors import TppError  # noqa: E402
from tpp_ros.joint_path import branch_names  # noqa: E402
from tpp_ros.resources import config_path, default_robot_path  # noqa: E402
from tpp_ros.robot.model import load_robot  # noqa: E402
from tpp_ros.tools.drives_report import bent_curve_poses, UR5E_WAYPOINTS  # noqa: E402

GRID = 1000


#: The nominal configurations of the 6-joint arms' random paths (the UR5e's of its table).
WAYPOINTS = {'ur5e': UR5E_WAYPOINTS,
             'puma560': ([0.2, -0.5, 0.3, 0.3, 0.6, 0.2], [-0.5, -0.8, 0.6, -0.4, 0.9, -0.3])}
ROBOTS = {'ur5e': load_robot(config_path('ur5e.urdf')),
          'puma560': load_robot(config_path('puma560.urdf')),
          'puma': load_robot(default_robot_path())}


def random_points(robot_name, rng, k):
    """Control points (3-joint PUMA) or poses (6-joint arms) of one random path."""
    if robot_name == 'puma':
        return rng.uniform([-0.7, -0.7, -0.2], [0.7, 0.7, 0.8], (2 if k % 2 else 4, 3))
    q0 = np.array(WAYPOINTS[robot_name][0]) + rng.uniform(-0.8, 0.8, 6)
    q1 = np.array(WAYPOINTS[robot_name][1]) + rng.uniform(-0.8, 0.8, 6)
    return bent_curve_poses(ROBOTS[robot_name], q0, q1)


def measure(robot_name, paths, grids, seed):
    """Print the margins' figures for ``paths`` random paths of one robot."""
    robot = ROBOTS[robot_name]
    rng = np.random.default_rng(seed)
    options = planner.PlanOptions(grid_points=GRID, conventional=False)
    worst = {R: 0.0 for R in grids}
    count = {R: 0 for R in grids}
    not_fastest = {R: 0 for R in grids}
    stop_worst, stop_count, used = 0.0, 0, 0
    saved = planner.RANK_GRID_POINTS
    for k in range(paths):
        points = random_points(robot_name, rng, k)
        try:
            path = planner.task_path(robot, points)
        except TppError:
            continue
        plans = {}
        for name in branch_names(robot, path):
            try:
                plans[name] = planner.plan_path(robot, points, replace(options, branch=name))
            except TppError:
                continue
        if len(plans) < 2:
            continue
        used += 1
        for name, plan in plans.items():
            if plan.nodes.node_count > GRID + 1:               # refined: the early stop
                unrefined, error = planner._grid_time(robot, path, options, name)
                margin = max(planner.RANK_MARGIN_MIN, planner.STOP_ERROR_GAIN * error)
                stop_worst = max(stop_worst, (unrefined / plan.cycle_time - 1.0) / margin)
                stop_count += 1
        best = min(plan.cycle_time for plan in plans.values())
        for R in grids:
            grid, _ = ranking_grid(path, R, GRID)
            for name, plan in plans.items():
                outcome, error = planner._ranked(robot, path, options, name, R, grid=grid)
                if outcome.cycle_time is None or not np.isfinite(error):
                    continue
                over = outcome.cycle_time / plan.cycle_time - 1.0
                worst[R] = max(worst[R], over / planner._rank_margin(error))
                count[R] += 1
            planner.RANK_GRID_POINTS = R
            plan_cache.clear()
            try:
                if planner.plan_path(robot, points, options).cycle_time > best * (1 + 1e-9):
                    not_fastest[R] += 1
            except TppError:
                not_fastest[R] += 1
            finally:
                planner.RANK_GRID_POINTS = saved
    print(f'{robot_name}: {used} paths with two or more branches that plan')
    for R in grids:
        print(f'  ranking grid {R:4d}: {count[R]:5d} branch plans, largest overestimate / margin '
              f'{worst[R]:.3f}, auto not the fastest: {not_fastest[R]}')
    print(f'  early stop: {stop_count} refined branch plans, largest (unrefined - refined) / '
          f'margin {stop_worst:.3f}')


def main(argv=None) -> int:
    """Measure on the robots asked for."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--paths', type=int, default=150)
    parser.add_argument('--grids', type=int, nargs='+', default=[25, 50, 100])
    parser.add_argument('--seed', type=int, default=2)
    parser.add_argument('--robots', nargs='+', default=['ur5e', 'puma560', 'puma'],
                        choices=sorted(ROBOTS))
    args = parser.parse_args(argv)
    print(f'ranking margin max({planner.RANK_MARGIN_MIN}, {planner.RANK_ERROR_GAIN} x row '
          f'error); early stop margin max({planner.RANK_MARGIN_MIN}, '
          f'{planner.STOP_ERROR_GAIN} x row error); requested grid {GRID}')
    for k, name in enumerate(args.robots):
        # The 3-joint PUMA: more paths (most random points leave one branch in its limits).
        measure(name, (7 if name == 'puma' else 1) * args.paths, args.grids, args.seed + k)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
