"""A sweep: its spec, the expanded grid, worker tasks, the cluster, and the futures graph that runs it."""
