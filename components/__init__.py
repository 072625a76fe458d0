"""Pure physics and control models (numpy/scipy, casadi for the NMPC).

No FMI and no file I/O lives here: the FMUs in ``fmus/`` and the command line in
``cosim/`` wrap these models.  All quantities are SI inside (m, s, N, kg, A, rad).
"""
