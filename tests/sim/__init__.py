"""Tests of the simulator (wais_ros.tools.sim)."""
