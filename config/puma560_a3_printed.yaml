# PUMA 560 treated as a 3R arm, as in the paper's Section 7 (Tables 1 and 2).
#
# Readings of the OCR'd tables (see docs/reproduction.md for their effect on the numbers):
# - Table 1 row 1 prints theta_2 and leaves d blank: it is theta_1 with d1 = 0.
# - Table 1 prints a3 = -0.2 m; common PUMA 560 data (and the rest of the paper's a2, d3, d4)
#   say |a3| ~ 0.0203 m. THIS file keeps the printed a3 = -0.2 m; the default
#   config/puma560.yaml reads a lost digit (a3 = -0.02 m).
# - Centres of mass (Table 2, cm) are read in each link's own DH frame.
# - Radii of gyration give the inertia about the centre of mass: I = m diag(Kx^2, Ky^2, Kz^2).
# - The end point is the wrist centre: frame-3 origin plus d4 along z3 (wrist joints ignored).
# - Actuator (rotor) inertia neglected, as the paper does before Eq. 19.
# - Gravity along -z of the base frame (the paper does not say).
name: puma560_3r_a3_printed
angle_unit: deg
gravity: [0.0, 0.0, -9.81]
tool_offset: [0.0, 0.0, 0.433]   # d4 along z3: the wrist centre
ik:
  solver: puma3r
joints:
  - name: joint_1
    dh: {a: 0.0, alpha: -90.0, d: 0.0, theta: 0.0}
    link: {mass: 2.27, com: [0.0, -0.216, 0.0], radii_of_gyration: [0.0408, 0.2494, 0.0255]}
    limits: {torque: [-40.0, 40.0], position: [-160.0, 160.0]}
  - name: joint_2
    dh: {a: 0.432, alpha: 0.0, d: 0.0, theta: 0.0}
    link: {mass: 15.91, com: [0.0, 0.0, 0.0], radii_of_gyration: [0.0408, 0.0882, 0.0255]}
    limits: {torque: [-130.0, 130.0], position: [-225.0, 45.0]}
  - name: joint_3
    dh: {a: -0.2, alpha: 90.0, d: 0.149, theta: 0.0}
    link: {mass: 11.36, com: [0.075, 0.0, 0.216], radii_of_gyration: [0.0863, 0.0882, 0.2494]}
    limits: {torque: [-30.0, 30.0], position: [-45.0, 225.0]}
