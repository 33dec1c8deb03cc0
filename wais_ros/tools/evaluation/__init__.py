"""Accuracy and cost of a run against the ground truth of a (simulated) recording."""
