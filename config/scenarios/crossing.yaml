# A person (radius 0.25 m) crosses the robot's straight path at 0.7 m/s, timed to meet it:
# the robot (0.22 m/s) reaches x = 2.5 after about 11.5 s, the person walks from y = 4.5 at
# 8 s (from rest) and is on the line y = 2 at about 11.75 s, then leaves the room.  A robot
# waiting anywhere with x < 2.1 (its start included) or at the goal is never touched.
name: crossing
description: a person crosses the path at 0.7 m/s, timed to meet the robot (issue 11)
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 2.5, y: 4.5, radius: 0.25, path: [[2.5, -0.5]], speed: 0.7, after: stop,
     start_time: 8.0, jitter: {start_time: 2.0, speed: 0.25}}
bounds: [0.0, 6.0, -1.0, 5.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
