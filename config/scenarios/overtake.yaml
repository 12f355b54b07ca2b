# A slow obstacle (a person with a walker, 0.08 m/s) 1.2 m ahead of the robot goes the same
# way, then turns aside at x = 3.8 (1.2 m before the goal) and stops off the line: the robot
# overtakes it or follows it.  It never comes back towards the start nor near the goal.
name: overtake
description: a slow obstacle ahead going the same way (issue 11)
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 1.2, y: 2.0, radius: 0.2, path: [[3.8, 2.0], [3.8, 3.6]], speed: 0.08, after: stop,
     jitter: {start_time: 2.0, speed: 0.25}}
bounds: [0.0, 6.0, 0.0, 4.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
