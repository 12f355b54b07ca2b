# A corridor 2.8 m wide (y 0.6 - 3.4).  A person (radius 0.25 m) 0.9 m ahead of the robot walks
# the same way at 0.45 m/s, faster than the robot, and stops on its route at (3.6, 2.1): the
# robot has to go round a person who was walking ahead and stood still, with room on either
# side (1.0 m above, 1.2 m below).  The person walks away from the start and stops 2.4 m
# before the goal: a robot standing at either is never touched.
name: stop_ahead
description: a person walks ahead of the robot and stops on its route (issue 18)
frame_id: world
start: {x: 0.4, y: 2.0, yaw: 0.0}
goal: {x: 6.0, y: 2.0}
obstacles:
  - {x: 1.3, y: 2.1, radius: 0.25, path: [[3.6, 2.1]], speed: 0.45, after: stop,
     start_time: 1.0, jitter: {start_time: 1.0, speed: 0.2}}
walls:
  - [0.0, 0.6, 7.0, 0.6]
  - [0.0, 3.4, 7.0, 3.4]
  - [0.0, 0.6, 0.0, 3.4]
  - [7.0, 0.6, 7.0, 3.4]
bounds: [0.0, 7.0, 0.0, 4.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
