"""The tools' ROS side: the nodes composed in one process, entry points, replay and record."""
