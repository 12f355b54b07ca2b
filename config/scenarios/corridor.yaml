# A corridor 1.6 m wide (y 0 - 1.6, x 0 - 8) with a door in its upper wall near each end.  A
# person (radius 0.25 m) comes in through the far door (x = 7.25), turns towards the robot and
# walks down the corridor at 0.8 m/s on its side of it (y = 1.28: 0.07 m from the wall), timed
# to meet the robot half way, and leaves through the near door (x = 1.45).  The robot drives
# down the middle (y = 0.8) from (0.4, 0.8) to (6.2, 0.7) and must keep to its side too.  A
# robot standing at its start or its goal is never touched (test/test_world.py).
name: corridor
description: a person walks towards the robot in a corridor 1.6 m wide (issue 18)
frame_id: world
start: {x: 0.4, y: 0.8, yaw: 0.0}
goal: {x: 6.2, y: 0.7}
obstacles:
  - {x: 7.25, y: 2.6, radius: 0.25, path: [[7.25, 1.28], [1.45, 1.28], [1.45, 2.6]],
     speed: 0.8, after: stop, start_time: 7.5, jitter: {start_time: 2.5, speed: 0.2}}
walls:
  - [0.0, 0.0, 8.0, 0.0]      # lower wall
  - [0.0, 1.6, 1.0, 1.6]      # upper wall, doors at x 1.0 - 1.9 and 6.8 - 7.7
  - [1.9, 1.6, 6.8, 1.6]
  - [7.7, 1.6, 8.0, 1.6]
  - [0.0, 0.0, 0.0, 1.6]      # ends
  - [8.0, 0.0, 8.0, 1.6]
bounds: [0.0, 8.0, -0.5, 3.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
