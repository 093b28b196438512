# Grasp rollout protocol (jaxgrasp.sim.SimConfig). Lengths m, forces N, times s.
# Steps per phase at timestep 0.004 s: approach 25 (0.10 s), close 30 (0.12 s: a parallel
# jaw's fingers travel max_width / 2 at max_force / finger_damping = 0.5 m/s, 0.09 s),
# lift 60 (0.24 s), hold 30 (0.12 s), shake 0 (off): 145 steps = 0.58 s per grasp.
timestep: 0.004
integrator: euler
solver_iterations: 10
ls_iterations: 6
impratio: 10.0
contact_timeconst: 0.02
contact_dmin: 0.95
settle_steps: 150
pregrasp_offset: 0.05
# The papers' approach: the hand stops when the contact force on it exceeds the limit (the
# PR2's fingertip pressure pads and the WAM's strain gauges stopped the approach on contact).
compliant_approach: true
approach_force_limit: 10.0
approach_steps: 25
close_steps: 30
lift_steps: 60
hold_steps: 30
shake_steps: 0
shake_amplitude: 0.02
shake_frequency: 4.0
lift_height: 0.15
finger_clearance: 0.01
close_overshoot: 0.01
surface_press_depth: 0.004
arm_stiffness: 5000.0
arm_damping: 60.0
arm_force_limit: 60.0
finger_mass: 0.2
finger_damping: 60.0
min_lift_fraction: 0.5
slip_tolerance: 0.02
max_speed: 50.0
max_approach_elevation: 0.5
num_threads: 2
