"""Benchmarks (run as modules, not tests): ``python -m benchmarks.<name>``."""
