"""
Perception: obstacles as the planner sees them.

Scan to circles, obstacle tracks (velocities), velocity-aware prediction and the obstacle
view (known circles, wall chains, scan circles).
"""
