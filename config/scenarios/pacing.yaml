# A person (radius 0.25 m) paces back and forth across the robot's route at x = 2.5, from
# y = 0.9 to y = 3.1 and back (0.6 m/s, slowing to turn round at each end), from the start
# of the run: the robot has to cross the person's lane between two passes.  The lane is
# 2.5 m from the start and the goal: a robot standing at either is never touched.
name: pacing
description: a person paces back and forth across the route (issue 18)
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 2.5, y: 0.9, radius: 0.25, path: [[2.5, 3.1]], speed: 0.6, after: reverse,
     jitter: {start_time: 3.0, speed: 0.2}}
bounds: [0.0, 6.0, 0.0, 4.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
