"""Fixture: imports cvxpy at module level (the server has no cvxpy)."""

import cvxpy

print(cvxpy.__name__)
