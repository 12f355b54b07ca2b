# A reference-bag scenario that makes both safety layers act (bags/README.md): with the
# influence range d* cut to 0.4 m the repulsion lets the robot skirt O3 (collinear, as in
# Fig. 9) and a second obstacle just before the goal inside the clearance guard's margin
# (widened to 0.15 m), and it reaches the goal region off its heading, where the goal-approach
# limit caps v.  Not a paper scenario.
name: guard_approach
description: collinear O3 and an obstacle before the goal, d* = 0.4 m, clearance margin 0.15 m
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 3.0, y: 2.0, radius: 0.2}
  - {x: 4.65, y: 2.0, radius: 0.2}
bounds: [0.0, 6.0, 0.0, 4.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {d_safe: 0.4, clearance_margin: 0.15}
