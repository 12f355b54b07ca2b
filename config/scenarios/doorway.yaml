# A hall 1.5 m wide (y 0.25 - 1.75) with a room on each side, their doors facing each other at
# x 3.0 - 3.9.  A person (radius 0.25 m) waits out of sight in the upper room, then steps out
# at 1.0 m/s, crosses the robot's route (y = 1.0) and goes into the lower room, timed to step
# out when the robot is about 0.8 m from the doors.  The step-out is far enough for a robot
# that sees the person at once to stop: wherever the robot is on its route, the person is
# first in its LiDAR's sight at least the travel over the latency (pose age + one period +
# the scan's age, 0.26 s at 0.22 m/s), plus the stopping distance from 0.22 m/s, plus both
# radii, from it (test/test_world.py checks it from this file).  A robot standing at its
# start or its goal is never touched.
name: doorway
description: a person steps out of a door onto the route and crosses it (issue 18)
frame_id: world
start: {x: 0.4, y: 1.0, yaw: 0.0}
goal: {x: 6.0, y: 1.0}
obstacles:
  - {x: 3.45, y: 2.8, radius: 0.25, path: [[3.45, -0.6]], speed: 1.0, after: stop,
     start_time: 8.7, jitter: {start_time: 2.5, speed: 0.2}}
walls:
  # hall
  - [0.0, 1.75, 3.0, 1.75]
  - [3.9, 1.75, 7.0, 1.75]
  - [0.0, 0.25, 3.0, 0.25]
  - [3.9, 0.25, 7.0, 0.25]
  - [0.0, 0.25, 0.0, 1.75]
  - [7.0, 0.25, 7.0, 1.75]
  # upper room (x 2.0 - 4.9, y 1.75 - 3.3) and lower room (y -1.2 - 0.25)
  - [2.0, 1.75, 2.0, 3.3]
  - [2.0, 3.3, 4.9, 3.3]
  - [4.9, 3.3, 4.9, 1.75]
  - [2.0, 0.25, 2.0, -1.2]
  - [2.0, -1.2, 4.9, -1.2]
  - [4.9, -1.2, 4.9, 0.25]
bounds: [0.0, 7.0, -1.2, 3.3]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
