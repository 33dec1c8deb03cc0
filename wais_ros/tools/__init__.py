"""The top floor: the ``wais`` command, the offline pipeline, the simulator, evaluation, replay,
record and launch. Tools import the nodes' algorithm packages and the ground floor, never the
other way round."""
