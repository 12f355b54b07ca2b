"""
Safety: the layers on the planner's command before it leaves.

The clearance guard and the goal-approach limit.
"""
