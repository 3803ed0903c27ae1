"""Fixture: imports cvxpy only inside a function, then calls it (fails at run time)."""

try:
    import rps.robotarium as robotarium
except ImportError:  # local fallback, as in main.py
    from rps_shim import install_rps_alias

    install_rps_alias()
    import rps.robotarium as robotarium

try:
    import rtamt  # installed locally, not on the server: the fallback branch must run
except ImportError:
    rtamt = None
print("rtamt available:", rtamt is not None)


def solve() -> float:
    """A QP with cvxpy (not on the server)."""
    import cvxpy as cp

    x = cp.Variable()
    return cp.Problem(cp.Minimize(cp.square(x - 1.0))).solve()


r = robotarium.Robotarium(number_of_robots=1, show_figure=False, sim_in_real_time=False)
x = r.get_poses()
print(solve())
r.step()
r.debug()
