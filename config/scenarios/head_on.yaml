# A person walks from in front of the goal towards the robot along its line (0.6 m/s, 0.1 m
# off the axis, from 3 s) and turns away at x = 0.9, before the robot's start; the robot must
# give way to one side.  A robot waiting at its start, at the goal or 0.6 m off the line is
# never touched.
name: head_on
description: a person walks head-on towards the robot, then turns off (issue 11)
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 4.6, y: 2.1, radius: 0.25, path: [[0.9, 2.1], [0.9, 4.6]], speed: 0.6, after: stop,
     start_time: 3.0, jitter: {start_time: 2.0, speed: 0.2}}
bounds: [0.0, 6.0, 0.0, 5.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
