"""Fixture: runs 1500 iterations (49.5 s) after initialization; declared 20 s in the test."""

import numpy as np

try:
    import rps.robotarium as robotarium
except ImportError:  # local fallback, as in main.py
    from rps_shim import install_rps_alias

    install_rps_alias()
    import rps.robotarium as robotarium

N = 1
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, sim_in_real_time=False)
for _ in range(1500):
    x = r.get_poses()
    r.set_velocities(np.arange(N), np.zeros((2, N)))
    r.step()
r.debug()
