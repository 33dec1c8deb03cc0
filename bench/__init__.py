"""Benchmarks (``make bench``): each module measures one room and prints its table.

Every figure is a ratio against a baseline measured in the same run (these machines are noisy),
with its target beside it. ``python -m bench`` runs them all; ``python -m bench.NAME`` one.
"""
