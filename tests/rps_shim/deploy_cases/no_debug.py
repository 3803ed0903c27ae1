"""Fixture: a correct loop that forgets r.debug() at its end."""

try:
    import rps.robotarium as robotarium
except ImportError:  # local fallback, as in main.py
    from rps_shim import install_rps_alias

    install_rps_alias()
    import rps.robotarium as robotarium

r = robotarium.Robotarium(number_of_robots=1, show_figure=False, sim_in_real_time=False)
for _ in range(10):
    x = r.get_poses()
    r.step()
