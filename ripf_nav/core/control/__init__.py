"""
Control: uncertain dynamics, the adaptive controller and velocity tracking.

The robot model (1)-(3), the adaptive controller (20)-(25), the controller driving the
uncertain robot (velocity tracking) and the closed loop of planner, controller and robot.
"""
