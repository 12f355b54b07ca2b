# A health-monitoring room (the paper's application, Sec. 1): 8 m x 6 m, six beds (0.9 m x
# 2.0 m, drawn as their outlines) head to the walls on both sides of a 2 m aisle (y 2 - 4),
# a cart parked by the right wall, and three people: a nurse crossing the aisle between the
# beds at x = 3.2 and back (after: reverse), a visitor walking
# from the lower right bay into the aisle and back (loop) and
# a carer walking the aisle's lower half slowly (reverse).  The robot enters at the door
# (0.4, 3.0) and goes to the bedside of the upper middle bed (5.4, 4.6).  No person's route
# comes within reach of the start, the goal or of a robot waiting by the aisle's upper edge
# at (2.7, 3.6), (4.4, 3.6) or (5.4, 3.6) (test/test_world.py).
name: ward
description: health-monitoring room with beds, a cart and three walking people (issue 11)
frame_id: world
start: {x: 0.4, y: 3.0, yaw: 0.0}
goal: {x: 5.4, y: 4.6}
obstacles:
  - {x: 7.5, y: 2.4, radius: 0.3}                        # cart
  - {x: 3.2, y: 1.0, radius: 0.25, path: [[3.2, 5.0]], speed: 0.5, after: reverse,
     start_time: 6.0, jitter: {start_time: 3.0, speed: 0.2}}             # nurse
  - {x: 5.75, y: 0.6, radius: 0.25, path: [[5.75, 2.7], [6.9, 3.0], [5.9, 2.9]],
     speed: 0.4, after: loop, jitter: {start_time: 2.0, speed: 0.2}}     # visitor
  - {x: 6.8, y: 2.5, radius: 0.25, path: [[1.0, 2.5]], speed: 0.3, after: reverse,
     start_time: 2.0, jitter: {start_time: 2.0, speed: 0.2}}             # carer
walls:
  # room
  - [0.0, 0.0, 8.0, 0.0]
  - [8.0, 0.0, 8.0, 6.0]
  - [8.0, 6.0, 0.0, 6.0]
  - [0.0, 6.0, 0.0, 3.8]
  - [0.0, 2.2, 0.0, 0.0]
  # beds, lower row (x 1.5-2.4, 4.0-4.9, 6.6-7.5; y 0.0-2.0)
  - [1.5, 2.0, 2.4, 2.0]
  - [1.5, 0.0, 1.5, 2.0]
  - [2.4, 0.0, 2.4, 2.0]
  - [4.0, 2.0, 4.9, 2.0]
  - [4.0, 0.0, 4.0, 2.0]
  - [4.9, 0.0, 4.9, 2.0]
  - [6.6, 2.0, 7.5, 2.0]
  - [6.6, 0.0, 6.6, 2.0]
  - [7.5, 0.0, 7.5, 2.0]
  # beds, upper row (same x; y 4.0-6.0)
  - [1.5, 4.0, 2.4, 4.0]
  - [1.5, 4.0, 1.5, 6.0]
  - [2.4, 4.0, 2.4, 6.0]
  - [4.0, 4.0, 4.9, 4.0]
  - [4.0, 4.0, 4.0, 6.0]
  - [4.9, 4.0, 4.9, 6.0]
  - [6.6, 4.0, 7.5, 4.0]
  - [6.6, 4.0, 6.6, 6.0]
  - [7.5, 4.0, 7.5, 6.0]
bounds: [0.0, 8.0, 0.0, 6.0]
limits: {v_max: 0.22, omega_max: 2.84}
# d_safe 0.8 m rather than 0.6 m: a person stepping into the aisle repels early enough for the
# robot to give way (chosen by benchmarks/moving_scenarios.py)
params: {d_safe: 0.8}
