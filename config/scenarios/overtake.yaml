# A slow obstacle (a person with a walker, 0.08 m/s) ahead of the robot goes the same way,
# past the goal and off the map: the robot overtakes it or follows it.  It starts 1.2 m ahead,
# so it never comes back towards a robot standing at the start.
name: overtake
description: a slow obstacle ahead going the same way (issue 11)
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 1.2, y: 2.0, radius: 0.2, path: [[8.0, 2.0]], speed: 0.08, after: stop,
     jitter: {start_time: 2.0, speed: 0.25}}
bounds: [0.0, 8.0, 0.0, 4.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
