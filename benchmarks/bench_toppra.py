"""Our full plan against toppra, paired and interleaved in one process; prints tables.

    .venv/bin/pip install -r requirements-bench.txt     # toppra==0.6.10 (make bench does it)
    .venv/bin/python benchmarks/bench_toppra.py [--repeat 30] [--grids 100 1000 10000]

The problem is the paper's example: its Bezier r0..r3, the PUMA 560 (3R) of
config/puma560.yaml, torque limits only, at rest at both ends. toppra gets exactly the same
joint path and dynamics:

- the path is :class:`JointPathForToppra`, a toppra geometric path whose q, q', q'' are
  tpp_ros's own ``JointPath.evaluate`` (the IK branch and Eq. 20's derivatives), so there is
  no spline fit and no interpolation error between the two;
- the torque constraint is toppra's ``JointTorqueConstraint`` with its a, b, c coefficients
  from three array calls of ``tpp_ros.robot.dynamics.inverse_dynamics`` (the recursive
  Newton-Euler of the planner; :class:`VectorTorqueConstraint`), not one Python call per state;
- the grid is our uniform grid of N intervals, the solver toppra's fastest (``seidel``, a
  Cython LP solver), the discretisation its default (collocation).

Timed, per grid, in one process, every repeat running each variant once in a random order:

- ``ours``: :func:`plan_path` from the control points (path, kinematics, dynamics, phase
  plane and refinement, sampling at 10 ms; the conventional trapezoid not included), with
  the plan cache emptied first;
- ``ours+conv``: the same with the conventional trapezoid (what the node reports);
- ``cached``: the same request repeated (the plan cache holds its path, kinematics and
  dynamics);
- ``tp solve``: toppra's solve step alone, ``compute_parameterization`` on an algorithm object
  built beforehand (path, coefficients and solver set up outside the clock);
- ``tp e2e``: toppra end to end: our joint path on the grid, the constraint, the algorithm
  (coefficients) and the solve.

The ratios are taken per repeat (toppra / ours on the same repeat, so that load shared by
both cancels) and their median printed, with the minimum of each variant's time. The
machine and its load (cores, load average, CPU, BLAS and its threads) are printed first: on a
shared machine compare ratios, not milliseconds. Cycle times are compared with a converged
reference: our planner at N = 64000, itself checked against the independent LP solver of
tpp_ros/reference/lp_solver.py (Richardson-extrapolated over three grids).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

import numpy as np
import scipy

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_plan import machine_description  # noqa: E402
from tpp_ros import paper, plan_cache  # noqa: E402
from tpp_ros.joint_path import JointPath  # noqa: E402
from tpp_ros.path import path_from_points  # noqa: E402
from tpp_ros.planner import plan_path, PlanOptions  # noqa: E402
from tpp_ros.reference.lp_solver import profile_time, reference_cycle_time  # noqa: E402
from tpp_ros.resources import default_robot_path  # noqa: E402
from tpp_ros.robot.dynamics import inverse_dynamics  # noqa: E402
from tpp_ros.robot.model import load_robot  # noqa: E402

try:
    import toppra
    import toppra.algorithm
    import toppra.constraint
    from toppra.interpolator import AbstractGeometricPath
except ImportError:
    raise SystemExit('bench_toppra: needs toppra: .venv/bin/pip install -r '
                     'requirements-bench.txt (or run make bench)') from None

REFERENCE_GRID = 64000
LP_GRIDS = (2000, 4000, 8000)


class JointPathForToppra(AbstractGeometricPath):
    """tpp_ros's joint path as a toppra geometric path: exact q(s), q'(s), q''(s).

    toppra asks for q, q' and q'' in three calls on the same positions; the last evaluation is
    kept so that the IK runs once per set of positions.
    """

    def __init__(self, joint_path: JointPath, length: float):
        self._jp = joint_path
        self._interval = np.array([0.0, float(length)])
        self._cache = (None, None)

    def __call__(self, path_positions, order=0):
        s = np.asarray(path_positions, dtype=float)
        scalar = s.ndim == 0
        key = np.atleast_1d(s).tobytes()
        if self._cache[0] != key:
            js = self._jp.evaluate(np.atleast_1d(s))
            self._cache = (key, (js.q, js.dq, js.ddq))
        out = self._cache[1][order]
        return out[0] if scalar else out

    @property
    def dof(self):
        return self._jp.robot.dof

    @property
    def path_interval(self):
        return self._interval


class VectorTorqueConstraint(toppra.constraint.JointTorqueConstraint):
    """toppra's torque constraint with a, b, c from three array calls of inverse_dynamics."""

    def __init__(self, robot, tau_lim):
        super().__init__(None, tau_lim, np.zeros(len(tau_lim)))
        self.robot = robot

    def compute_constraint_params(self, path, gridpoints):
        dof = path.dof
        q, qs, qss = path.eval(gridpoints), path.evald(gridpoints), path.evaldd(gridpoints)
        zero = np.zeros_like(q)
        c = inverse_dynamics(self.robot, q, zero, zero)
        a = inverse_dynamics(self.robot, q, zero, qs) - c
        b = inverse_dynamics(self.robot, q, qs, qss) - c
        F = np.vstack((np.eye(dof), -np.eye(dof)))
        g = np.concatenate((self.tau_lim[:, 1], -self.tau_lim[:, 0]))
        return a, b, c, F, g, None, None


def ours(robot, grid, conventional=False, cached=False):
    """One full plan from the control points; returns (plan, ms).

    The plan cache is emptied first; if ``cached`` the same request is then planned once
    before, outside the clock, so that the timed plan is a repeated request.
    """
    options = PlanOptions(grid_points=grid, conventional=conventional)
    plan_cache.clear()
    if cached:
        plan_path(robot, paper.CONTROL_POINTS, options)
    start = time.perf_counter()
    plan = plan_path(robot, paper.CONTROL_POINTS, options)
    return plan, (time.perf_counter() - start) * 1e3


def toppra_setup(robot, grid):
    """Build toppra's problem on our joint path: (algorithm, grid s, joint path)."""
    path = path_from_points(paper.CONTROL_POINTS)
    s = path.grid(grid).s
    joint_path, _ = JointPath.build(robot, path, s)
    tpath = JointPathForToppra(joint_path, path.length)
    limits = np.stack((robot.torque_min, robot.torque_max), axis=1)
    constraint = VectorTorqueConstraint(robot, limits)
    algo = toppra.algorithm.TOPPRA([constraint], tpath, gridpoints=s, solver_wrapper='seidel')
    return algo, s, joint_path


def toppra_solve(algo, s):
    """Solve a built problem: (squared path speed on s, ms)."""
    start = time.perf_counter()
    _, sd, _, _ = algo.compute_parameterization(0.0, 0.0, return_data=True)
    ms = (time.perf_counter() - start) * 1e3
    if sd is None:
        raise SystemExit(f'bench_toppra: toppra found no parameterisation at N = {len(s) - 1}')
    return sd ** 2, ms


def toppra_end_to_end(robot, grid):
    """Set up and solve: (squared path speed, ms, s, joint path)."""
    start = time.perf_counter()
    algo, s, joint_path = toppra_setup(robot, grid)
    x, _ = toppra_solve(algo, s)
    return x, (time.perf_counter() - start) * 1e3, s, joint_path


VARIANTS = ('ours', 'ours+conv', 'cached', 'tp solve', 'tp e2e')


def bench_grid(robot, grid, repeat, rng):
    """Interleaved, paired timings of every variant at one grid size."""
    def run(name):
        if name == 'ours':
            return ours(robot, grid)[1]
        if name == 'ours+conv':
            return ours(robot, grid, conventional=True)[1]
        if name == 'cached':
            return ours(robot, grid, cached=True)[1]
        if name == 'tp solve':
            algo, s, _ = toppra_setup(robot, grid)
            return toppra_solve(algo, s)[1]
        return toppra_end_to_end(robot, grid)[1]

    for name in VARIANTS:                                   # warm-up
        run(name)
    times = {name: [] for name in VARIANTS}
    for _ in range(repeat):
        for name in rng.permutation(VARIANTS):
            times[name].append(run(name))
    times = {k: np.array(v) for k, v in times.items()}
    plan, _ = ours(robot, grid)
    x, _, s, joint_path = toppra_end_to_end(robot, grid)
    return {'times': times, 'nodes': len(plan.rows.s), 'T_ours': plan.cycle_time,
            'T_tp': profile_time(s, x), 'tp_excess': torque_excess(robot, joint_path, s, x),
            'repeat': repeat}


def torque_excess(robot, joint_path, s, x, points=11):
    """Largest tau / limit of a profile x(s) between (and at) the nodes.

    The profile is taken as toppra's parametrizer takes it, constant path acceleration
    u_k = (x_k+1 - x_k) / (2 ds_k) on each interval; the torques come from the same inverse
    dynamics at ``points`` positions across every interval.
    """
    ds = np.diff(s)
    u = np.diff(x) / (2.0 * ds)
    worst = 0.0
    for f in np.linspace(0.0, 1.0, points):
        sm, xm = s[:-1] + f * ds, x[:-1] + f * np.diff(x)
        js = joint_path.evaluate(sm)
        tau = inverse_dynamics(robot, js.q, js.dq * np.sqrt(np.maximum(xm, 0.0))[:, None],
                               js.dq * u[:, None] + js.ddq * xm[:, None])
        worst = max(worst, float(np.where(tau >= 0.0, tau / robot.torque_max,
                                          tau / robot.torque_min).max()))
    return worst


def reference(robot, lp=True):
    """Converged cycle time (ours at REFERENCE_GRID) and the LP solver's extrapolation."""
    fine = plan_path(robot, paper.CONTROL_POINTS,
                     PlanOptions(grid_points=REFERENCE_GRID, conventional=False)).cycle_time
    if not lp:
        return fine, float('nan')

    def rows(k):
        r = plan_path(robot, paper.CONTROL_POINTS,
                      PlanOptions(grid_points=k, conventional=False)).rows
        return r.s, r.c, r.b, r.g, r.lo, r.hi, r.x_cap

    return fine, reference_cycle_time(rows, grids=LP_GRIDS).T


def machine_load() -> str:
    """Cores, load average, BLAS and its thread settings: how busy the machine is."""
    load = ', '.join(f'{v:.2f}' for v in os.getloadavg())
    try:
        blas = np.show_config(mode='dicts')['Build Dependencies']['blas']
        blas = f'{blas["name"]} {blas.get("version", "")}'.strip()
    except Exception:                                       # noqa: B902 (any numpy)
        blas = 'unknown BLAS'
    threads = ', '.join(f'{k}={os.environ[k]}' for k in (
        'OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS') if k in os.environ)
    return (f'nproc {os.cpu_count()}, load average {load} (1, 5, 15 min), {blas}, BLAS '
            f'threads: {threads or "not set (BLAS default: one per core)"}')


def main(argv=None) -> int:
    """Run the benchmark and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=30)
    parser.add_argument('--grids', type=int, nargs='+', default=[100, 1000, 10000])
    parser.add_argument('--seed', type=int, default=14)
    parser.add_argument('--no-lp', action='store_true', help='skip the LP reference check')
    args = parser.parse_args(argv)
    robot = load_robot(default_robot_path())
    rng = np.random.default_rng(args.seed)
    print(f'machine: {machine_description()}, numpy {np.__version__}, scipy '
          f'{scipy.__version__}, toppra 0.6.10 (seidel)')
    print(f'load at start: {machine_load()}')
    print("problem: the paper's Bezier, PUMA 560 (3R), torque limits, rest to rest\n")
    results = {}
    for grid in args.grids:
        results[grid] = bench_grid(robot, grid, max(5, args.repeat // (1 + grid // 2000)), rng)
    print(f'load at end: {machine_load()}\n')
    print('minimum over the repeats, ms (variants interleaved in a random order per repeat):')
    print(f'{"N":>6} {"nodes":>6} {"reps":>5} | ' + ' '.join(f'{v:>10}' for v in VARIANTS))
    for grid, r in results.items():
        t = r['times']
        print(f'{grid:>6} {r["nodes"]:>6} {r["repeat"]:>5} | '
              + ' '.join(f'{t[v].min():10.2f}' for v in VARIANTS))
    print('\nmedian over the repeats of the per-repeat ratio (> 1: ours faster):')
    print(f'{"N":>6} | {"tp solve/ours":>14} {"tp e2e/ours":>12} {"tp solve/ours+conv":>19} '
          f'{"ours/cached":>12}')
    for grid, r in results.items():
        t = r['times']
        print(f'{grid:>6} | {np.median(t["tp solve"] / t["ours"]):14.2f} '
              f'{np.median(t["tp e2e"] / t["ours"]):12.2f} '
              f'{np.median(t["tp solve"] / t["ours+conv"]):19.2f} '
              f'{np.median(t["ours"] / t["cached"]):12.2f}')
    T_ref, T_lp = reference(robot, lp=not args.no_lp)
    print(f'\nreference cycle time: ours at N = {REFERENCE_GRID}: {T_ref:.7f} s; LP solver '
          f'(Richardson over N = {LP_GRIDS}): {T_lp:.7f} s (relative difference '
          f'{abs(T_lp - T_ref) / T_ref:.1e})')
    print(f'{"N":>6} {"T ours (s)":>11} {"error":>9} {"T toppra (s)":>13} {"error":>9} '
          f'{"toppra max tau/limit":>21}')
    for grid, r in results.items():
        print(f'{grid:>6} {r["T_ours"]:11.7f} {(r["T_ours"] - T_ref) / T_ref:9.1e} '
              f'{r["T_tp"]:13.7f} {(r["T_tp"] - T_ref) / T_ref:9.1e} {r["tp_excess"]:21.4f}')
    print('(both toppra variants solve the same problem: one cycle time; toppra max tau/limit: '
          'over 11 points per interval of its profile with constant path acceleration, as its '
          'parametrizer; ours stays within 1.001 on a 10x finer resampling, '
          'test/test_planner.py)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
