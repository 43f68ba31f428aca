"""The run-time side of trlang: the cognitive hierarchy and the nodes run in it."""
