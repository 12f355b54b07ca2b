"""
Simulation: worlds, offline runs and benchmarks.

The moving world, the offline motion models, the simulated LiDAR and motion capture, the
Monte-Carlo trials and their statistics, benchmark runs, scenarios and sweep tasks.
"""
