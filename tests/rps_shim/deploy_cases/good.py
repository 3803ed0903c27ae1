"""Fixture: two robots drive apart for 40 iterations, then report (passes the preflight)."""

import numpy as np

try:
    import rps.robotarium as robotarium
except ImportError:  # local fallback, as in main.py
    from rps_shim import install_rps_alias

    install_rps_alias()
    import rps.robotarium as robotarium

N = 2
ITERATIONS = 40
initial_conditions = np.array([[-0.5, 0.5], [0.0, 0.0], [np.pi, 0.0]])  # facing away
r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=False,
    sim_in_real_time=False,
    initial_conditions=initial_conditions,
)
for _ in range(ITERATIONS):
    x = r.get_poses()
    r.set_velocities(np.arange(N), np.array([[0.05, 0.05], [0.0, 0.0]]))
    r.step()
r.debug()
