# A harder family beside the paper's random dense map (random_dense.yaml, Table 2):
# its parameters with one change: 60 circular obstacles (twice Table 2's).
name: random_dense_60
description: Table 2 family, 60 obstacles instead of 30 (issue 12)
frame_id: world
start: {x: 0.0, y: 0.0, yaw: 0.7853981633974483}
goal: {x: 100.0, y: 100.0}
obstacles: []
bounds: [0.0, 120.0, 0.0, 120.0]
limits: {v_max: 1.0, omega_max: 2.84}   # SPEC 9: the unicycle variant uses 1 m/s here
random: {size: [120.0, 120.0], count: 60, radius: 2.0, start_clearance: 1.0, seed: 0}
params:
  k_att: 0.3
  k_rep: 10000.0
  d_safe: 20.0
  alpha_max: 0.2617993877991494
  sigma: random_map
  sigma_lambda: [100.0, 1.0, 5.0]
  k_v: 0.1
  goal_tolerance: 0.5
  robot_radius: 0.0          # point robot (SPEC 9)
  stall_distance: 0.5        # 0.25 W step with W = 20, step = 0.1
  step: 0.1
  dt: 0.1
  max_cycles: 3000
