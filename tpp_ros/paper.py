"""The paper's example (Section 7) and the figures it reports, for comparison."""

import numpy as np

#: Control points r0..r3 of the cubic Bezier path, m (Section 7).
CONTROL_POINTS = np.array([[0.4, -0.4, -0.1],
                           [0.5, -0.05, 0.04],
                           [0.5, 0.2, 0.5],
                           [0.4, 0.4, 0.3]])

#: What the paper reports (Section 7).
REPORTED = {
    'path_length': 1.064,            # m ("1064 mm"; the printed points give 973 mm)
    'cycle_time': 0.419,             # s, optimal along the Bezier
    'conventional_cycle_time': 0.542,  # s, "constant velocity and acceleration"
    'reduction_percent': 23.0,
    'line_length': 0.894,            # m, straight line r0 -> r3
    'line_cycle_time': 0.504,        # s, optimal along the line
}
