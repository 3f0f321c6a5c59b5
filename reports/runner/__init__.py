"""Running solvers: the suite, the benchmark and the verification sweeps. Writes runs and
hands them to :mod:`reports.compare`."""
