"""Control mathematics, pure and I/O-free: robot model, outputs, CLF-QP, TSC-QP, H-LIP."""
