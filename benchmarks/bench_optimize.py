"""Time the path optimiser (tpp_ros.path_design) on a few guesses; print a table.

    .venv/bin/python benchmarks/bench_optimize.py [--repeat 3] [--seeds 0]

For each case, ``optimize_control_points`` with its defaults (the planner's default options,
full grid 1000): the full-grid cycle time of the guess and of the answer, the objective
evaluations, what ran, and the wall time and CPU time of the whole call (search and full-grid
plans), median over ``--repeat`` runs in one process, each a first request (the plan cache
emptied before it). The machine's load average is printed before and after: on a shared
machine the wall time wanders, the CPU time of the process less.

Cases: the paper's Bezier (issue 14: a 5500-evaluation differential evolution reached
0.5931 s there), the straight line as the guess, the paper's Bezier split at u = 1/2 into a
smooth composite of 7 points (9 free coordinates: the global phase runs with 27 members),
and a zigzag of 4 strokes with free junctions (24 free coordinates: local runs only).

``--seeds K`` also runs the paper's case with the global phase's seeds 0..K-1 and prints the
cycle time of each: how much the answer depends on the seed (the default seed is fixed).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tpp_ros import paper, plan_cache  # noqa: E402
from tpp_ros.path_design import DesignOptions, optimize_control_points  # noqa: E402
from tpp_ros.resources import default_robot_path  # noqa: E402
from tpp_ros.robot.model import load_robot  # noqa: E402

#: The best time a long global search found for the paper's example (issue 14), s.
GLOBAL_BEST = 0.5931


def split_bezier(points: np.ndarray) -> np.ndarray:
    """Return the 7 control points of a cubic Bezier split at u = 1/2 (de Casteljau)."""
    r = points
    a, b, c = (r[0] + r[1]) / 2, (r[1] + r[2]) / 2, (r[2] + r[3]) / 2
    d, e = (a + b) / 2, (b + c) / 2
    return np.array([r[0], a, d, (d + e) / 2, e, c, r[3]])


def zigzag(strokes: int) -> np.ndarray:
    """Return a composite path of straight strokes (corners at the junctions)."""
    way = np.array([[0.45, -0.3 + 0.12 * k, 0.2 * (k % 2)] for k in range(strokes + 1)])
    pts = [way[0]]
    for a, b in zip(way[:-1], way[1:]):
        pts += [a + (b - a) / 3, a + 2 * (b - a) / 3, b]
    return np.array(pts)


CASES = {
    "paper's Bezier": (paper.CONTROL_POINTS, DesignOptions()),
    'straight line': (paper.CONTROL_POINTS[[0, 3]], DesignOptions()),
    'Bezier split in 2': (split_bezier(paper.CONTROL_POINTS), DesignOptions()),
    'zigzag, free junctions': (zigzag(4), DesignOptions(free_junctions=True)),
}


def run(robot, points, design, repeat):
    """Return the last design and the median wall and CPU time, s, of ``repeat`` calls."""
    walls, cpus = [], []
    for _ in range(repeat):
        plan_cache.clear()
        wall, cpu = time.perf_counter(), time.process_time()
        result = optimize_control_points(robot, points, design=design)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return result, float(np.median(walls)), float(np.median(cpus))


def load() -> str:
    """Return the 1, 5 and 15 minute load averages."""
    return ', '.join(f'{v:.2f}' for v in os.getloadavg())


def main(argv=None) -> None:
    """Print the table (and the seed study if asked)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--seeds', type=int, default=0)
    args = parser.parse_args(argv)
    robot = load_robot(default_robot_path())
    print(f'load average before: {load()} ({os.cpu_count()} cores); median of {args.repeat}')
    print(f'{"case":>24} {"points":>6} {"guess s":>8} {"optimum s":>9} {"vs 0.5931":>9} '
          f'{"evals":>5} {"wall s":>6} {"CPU s":>6}  method')
    for name, (points, design) in CASES.items():
        result, wall, cpu = run(robot, points, design, args.repeat)
        gap = (f'{result.cycle_time / GLOBAL_BEST - 1:+.3%}' if len(points) <= 4 else '')
        print(f'{name:>24} {len(result.points):>6} {result.start_cycle_time:>8.4f} '
              f'{result.cycle_time:>9.4f} {gap:>9} {result.evaluations:>5} {wall:>6.2f} '
              f'{cpu:>6.2f}  {result.method}')
    if args.seeds:
        print(f"\nthe paper's Bezier, the global phase's seed 0..{args.seeds - 1}:")
        times = []
        for seed in range(args.seeds):
            result, wall, _ = run(robot, paper.CONTROL_POINTS, DesignOptions(seed=seed), 1)
            times.append(result.cycle_time)
            print(f'  seed {seed:>2}: {result.cycle_time:.4f} s, {wall:.2f} s wall')
        times = np.array(times)
        print(f'  median {np.median(times):.4f} s; within 0.1 % of {GLOBAL_BEST} s: '
              f'{int((times <= GLOBAL_BEST * 1.001).sum())} of {len(times)}')
    print(f'load average after: {load()}')


if __name__ == '__main__':
    main()
