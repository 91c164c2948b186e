"""Route to trajectory (work in progress).

This package will hold the thesis cubic spline (section 4.3, eq. 4.22), time parametrisation under
wheel limits, CasADi minimum-time smoothing, QP corridor smoothing with OSQP, and in
``trajopt.control`` the tracking controllers (thesis point and segment following, and stronger ones).
"""
