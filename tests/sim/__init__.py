"""Tests of the simulator (wais_ros.sim)."""
