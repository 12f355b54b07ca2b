# A person walks onto the robot's path from the side (0.6 m/s) and stops on it at (3, 2): the
# robot has to go round a standing person.  It arrives (from 5 s, +- 2 s jitter) about when the
# robot gets there.  The person never comes near the start or the goal.
name: stopped_person
description: a person walks onto the path and stops on it (issue 11)
frame_id: world
start: {x: 0.0, y: 2.0, yaw: 0.0}
goal: {x: 5.0, y: 2.0}
obstacles:
  - {x: 3.0, y: 4.2, radius: 0.25, path: [[3.0, 2.0]], speed: 0.6, after: stop,
     start_time: 5.0, jitter: {start_time: 2.0, speed: 0.2}}
bounds: [0.0, 6.0, 0.0, 5.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
