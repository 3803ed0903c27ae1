"""Fixture: two robots 0.6 m apart drive head-on into each other (no barrier certificate)."""

import numpy as np

try:
    import rps.robotarium as robotarium
except ImportError:  # local fallback, as in main.py
    from rps_shim import install_rps_alias

    install_rps_alias()
    import rps.robotarium as robotarium

N = 2
initial_conditions = np.array([[-0.3, 0.3], [0.0, 0.0], [0.0, np.pi]])  # facing each other
r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=False,
    sim_in_real_time=False,
    initial_conditions=initial_conditions,
)
for _ in range(120):  # 0.1 m/s each: they meet after ~2.5 s (~75 iterations)
    x = r.get_poses()
    r.set_velocities(np.arange(N), np.array([[0.1, 0.1], [0.0, 0.0]]))
    r.step()
r.debug()
