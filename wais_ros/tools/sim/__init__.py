"""The simulator behind ``wais sim``: Wi-Fi CSI and drifting odometry from physics.

A scenario (``config/scenarios/*.yaml``) describes a floor plan with wall materials, access
points, a radio on a robot, a route and an odometry model; :func:`simulate` writes the recording
``/csi``, ``/odom``, ``/ground_truth``, ``/ground_truth/access_points`` plus ``params.yaml``.
"""

from wais_ros.tools.sim.scenario import Scenario, list_scenarios, load_scenario
from wais_ros.tools.sim.simulate import SimulationSummary, simulate

__all__ = ["Scenario", "SimulationSummary", "list_scenarios", "load_scenario", "simulate"]
