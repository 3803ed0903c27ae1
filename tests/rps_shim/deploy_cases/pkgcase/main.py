"""Fixture: a main file importing a local package with a subpackage (bundled by the tests)."""

import numpy as np

try:
    import rps.robotarium as robotarium
except ImportError:  # local fallback, as in main.py
    from rps_shim import install_rps_alias

    install_rps_alias()
    import rps.robotarium as robotarium

import fixpkg
from fixpkg.sub.heavy import speed

N = 2
r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=False,
    sim_in_real_time=False,
    initial_conditions=np.array([[-0.5, 0.5], [0.0, 0.0], [np.pi, 0.0]]),  # facing away
)
for _ in range(30):
    x = r.get_poses()
    r.set_velocities(np.arange(N), np.array([[speed(), speed()], [0.0, 0.0]]))
    r.step()
np.save("fixture_poses.npy", r.get_poses())
print("answer", fixpkg.core.answer())
r.debug()
