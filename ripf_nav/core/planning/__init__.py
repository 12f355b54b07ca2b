"""
The planner: RI-APF fields, cycles, escape, progress and reachability.

The potential fields (7)-(16), the batched (numpy, many trials) and the scalar (one robot)
control cycle, the ri-apf-plus escape, the progress measure and maps without a path.
"""
