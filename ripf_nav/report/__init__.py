"""Reproduction experiments and every figure (the only matplotlib users)."""
