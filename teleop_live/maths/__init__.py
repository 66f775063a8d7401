"""Each equation of the paper once, as compiled (numba) functions beside its docstring: the
linear algebra, the surface, the envelope, the barrier, the RBF network, the recovery and the
reaching law."""
