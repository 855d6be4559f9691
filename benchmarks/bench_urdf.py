"""Time the generic serial-chain kinematics and dynamics on a URDF arm (not a test).

Usage: ``python benchmarks/bench_urdf.py [urdf] [N]`` (default config/ur5e.urdf, N = 1000).
Prints the best of many single calls, in ms, which is the figure least disturbed by other jobs
on the cores, next to today's 3-joint DH Newton-Euler pass for scale; for the UR5e also the
stages of its pose path's joint path (closed-form IK, frames, 6x6 solve, J_dot q_dot, m, b, g)
on 100 and N intervals.
"""

from pathlib import Path
import sys
import timeit

import numpy as np

from tpp_ros.errors import TppError
from tpp_ros.joint_path import branch_names, JointPath, task_of
from tpp_ros.robot.chain import chain_frames, link_inertia, newton_euler3
from tpp_ros.robot.model import load_robot
from tpp_ros.robot.pose_ik import closed_form_unpolished
from tpp_ros.robot.serial_dynamics import (serial_frames, serial_inverse_dynamics,
                                           serial_newton_euler, serial_reduced_dynamics,
                                           tool_bias, tool_jacobian)
from tpp_ros.robot.urdf import load_urdf
from tpp_ros.task_path import pose_path_from_poses
from tpp_ros.tools.drives_report import ur5e_poses

ROOT = Path(__file__).resolve().parents[1]


def best_ms(call, repeat=2000):
    """Return the fastest of ``repeat`` single calls, ms."""
    return min(timeit.repeat(call, number=1, repeat=repeat)) * 1e3


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else ROOT / 'config' / 'ur5e.urdf'
    N = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
    chain = load_urdf(path, physical_inertia=False)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-2.0, 2.0, (N, chain.dof)) for _ in range(3))
    fr = serial_frames(chain, q)
    base = -chain.gravity[:, None, None]
    rows = [
        ('load_urdf', lambda: load_urdf(path, physical_inertia=False)),
        ('frames (FK, com, inertia axes)', lambda: serial_frames(chain, q)),
        ('Newton-Euler pass (given frames)',
         lambda: serial_newton_euler(chain, fr, qd.T[:, None], qdd.T[:, None], base)),
        ('Newton-Euler at rest (given frames)',
         lambda: serial_newton_euler(chain, fr, None, qdd.T[:, None], base)),
        ('tool Jacobian (given frames)', lambda: tool_jacobian(chain, fr)),
        ('tool J_dot q_dot (given frames)', lambda: tool_bias(chain, fr, qd.T)),
        ('inverse dynamics (frames included)', lambda: serial_inverse_dynamics(chain, q, qd, qdd)),
        ('m, b, g of Eq. 21 (frames included)',
         lambda: serial_reduced_dynamics(chain, q, qd, qdd)),
    ]
    robot = load_robot(ROOT / 'config' / 'puma560.yaml')
    f3 = chain_frames(robot, q[:, :3])
    links = link_inertia(robot, f3)
    rows.append(('for scale: chain.py 3R Newton-Euler pass',
                 lambda: newton_euler3(robot, f3, links, qd[:, :3].T[:, None],
                                       qdd[:, :3].T[:, None], base)))
    print(f'{chain.name}: {chain.dof} joints, N = {N}, best of single calls, ms')
    for label, call in rows:
        print(f'  {label:42s} {best_ms(call):7.3f}')
    if Path(path).name == 'ur5e.urdf':
        pose_path_rows(N)


def pose_path_rows(N):
    """Time the joint path stages of the UR5e pose Bezier (bench_urdf_plan.py), 100 and N."""
    arm = load_robot(ROOT / 'config' / 'ur5e.urdf')
    kin = arm.kinematics
    poses = ur5e_poses(arm)
    names = branch_names(arm)
    name = 'shoulder_left-elbow_down-wrist_down'           # the branch the plan takes
    for nodes in (100, N):
        grid = pose_path_from_poses(poses).grid(nodes)
        task = task_of(pose_path_from_poses(poses), grid.s, grid.piece)
        js = JointPath.build(arm, pose_path_from_poses(poses), grid.s, name, grid.piece)[1]
        J = kin.task_jacobian(js.chain, 6)

        def fresh(call):
            """``call(path, grid)`` on a new path: nothing kept from an earlier call."""
            def run():
                path = pose_path_from_poses(poses)
                kin._last_task = None
                call(path, path.grid(nodes))
            return run

        def every_branch(path, grid):
            for branch in names:
                try:
                    JointPath.build(arm, path, grid.s, branch, grid.piece)
                except TppError:
                    pass

        rows = [
            ('pose path and grid (no evaluation)', fresh(lambda path, grid: None)),
            ('task x, x_s, x_ss and R on the nodes',
             fresh(lambda path, grid: task_of(path, grid.s, grid.piece))),
            ('closed form, 8 branches (unpolished)',
             lambda: closed_form_unpolished(kin.chain, task.p, task.R, names)),
            ('frames (FK, com, inertia axes)', lambda: kin.frames(js.q)),
            ('smallest singular values (6x6)', lambda: kin.smallest_singular_value(J)),
            ('q\' = J^-1 x_s (6x6 solve)', lambda: kin.apply(kin.inverse(J), task.x_s.T)),
            ('J_dot q_dot', lambda: kin.task_bias(js.chain, js.dq.T, 6)),
            ('m, b, g of Eq. 21 (given frames)',
             lambda: kin.reduced_dynamics(js.q, js.dq, js.ddq, js.chain)),
            (f'JointPath.build, branch {name[:14]}..',
             fresh(lambda path, grid: JointPath.build(arm, path, grid.s, name, grid.piece))),
            ('JointPath.build, all 8 branches', fresh(every_branch)),
        ]
        print(f'UR5e pose Bezier (bench_urdf_plan.py), {nodes} intervals, best of single calls, '
              'ms (path rows: a new path each call)')
        for label, call in rows:
            print(f'  {label:42s} {best_ms(call, repeat=200):7.3f}')


if __name__ == '__main__':
    main()
