# graspd daemon.
