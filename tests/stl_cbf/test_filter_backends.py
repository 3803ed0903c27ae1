"""The filter backends agree (1e-6, same status) in both modes; cvxopt ignores global options."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    BackendUnavailableError,
    BoxInputSet,
    CBFFilter,
    ExpertTube,
    FilterStatus,
    SingleIntegrator,
    Unicycle,
    WheelSpeedLimit,
)
from stl_cbf.safety_filter import FEASIBILITY_TOL, RELAX_MARGIN

BOX = BoxInputSet.paper()
HEXAGON = BOX & WheelSpeedLimit()
INPUT_SETS = {"none": None, "box": BOX, "box&wheels": HEXAGON}
BACKENDS = ("closed_form", "cvxopt", "cvxpy")
MODES = ("project", "qp")
Q_PAPER = np.diag([1.0, 1.0, 0.0])

FILTERS = {
    (name, mode, backend): CBFFilter(Unicycle(), input_set=U, mode=mode, backend=backend)
    for name, U in INPUT_SETS.items()
    for mode in MODES
    for backend in BACKENDS
}


@st.composite
def tube_cases(draw):
    """A unicycle near a straight-line expert: inside, on and outside the tube, any heading."""
    rho = draw(st.floats(0.0, 0.3))
    speed = draw(st.floats(0.0, 0.3))
    direction = draw(st.floats(-math.pi, math.pi))
    T = 41
    k = np.arange(T)[:, None] * 0.25
    values = np.hstack([speed * k * math.cos(direction), speed * k * math.sin(direction), 0 * k])
    tube = ExpertTube(values, dt=0.25, rho=rho, lipschitz=1.0, Q=Q_PAPER, degenerate=rho == 0.0)
    t = draw(st.floats(0.0, 12.0))
    s, _ = tube.reference(t)
    radius = draw(st.floats(0.0, 0.5))
    phi = draw(st.floats(-math.pi, math.pi))
    # heading: arbitrary, or exactly perpendicular to the error (L_g h = 0 up to rounding)
    perpendicular = draw(st.booleans())
    theta = phi + math.pi / 2 if perpendicular else draw(st.floats(-math.pi, math.pi))
    x = np.array([s[0] + radius * math.cos(phi), s[1] + radius * math.sin(phi), theta])
    u_nominal = [draw(st.floats(-0.5, 0.5)), draw(st.floats(-3.0, 3.0))]
    return x, t, u_nominal, tube


def _cases_agree(results, tol=1e-6):
    reference = results["closed_form"]
    for name, result in results.items():
        assert result.status == reference.status, (name, result, reference)
        np.testing.assert_allclose(result.u, reference.u, atol=tol, rtol=0, err_msg=name)
        assert not result.fallback, name


@pytest.mark.parametrize("set_name", list(INPUT_SETS))
@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=60)  # x 6 combinations x 3 backends; CI time budget
@given(case=tube_cases())
def test_backends_agree_on_the_unicycle_tube(set_name, mode, case):
    x, t, u_nominal, tube = case
    results = {b: FILTERS[(set_name, mode, b)].filter_tube(x, t, u_nominal, tube) for b in BACKENDS}
    _cases_agree(results)


# L_g h components: 0 or at least 1e-6 in magnitude. Smaller (but non-zero) ones ask the QP
# without limits for corrections beyond 1e6 input units, which the closed form computes and the
# interior-point solvers may not (the filter then falls back, flagged; not what is tested here).
coefficient = st.floats(-2, 2).map(lambda v: round(v, 6))
raw_vector = st.tuples(coefficient, coefficient)


@pytest.mark.parametrize("set_name", ["box", "box&wheels"])
@settings(max_examples=80)
@given(
    lg=st.one_of(
        raw_vector,
        st.tuples(coefficient, st.just(0.0)),  # normal of a box edge: an edge is supporting
        st.tuples(st.just(0.0), coefficient),
        coefficient.map(lambda s: (s, s * 0.055)),  # normal of a slanted hexagon edge
    ),
    c=st.floats(-1.0, 1.5),
    u_nominal=st.tuples(st.floats(-0.5, 0.5), st.floats(-3, 3)),
)
def test_backends_agree_on_raw_constraints_including_supporting_edges(set_name, lg, c, u_nominal):
    # Single integrator in R^2 with h = -c / 2 (alpha = 2), dh/dx = lg: the constraint lg . u >= c.
    results = {
        b: CACHED_SI[(set_name, b)].filter([0, 0], u_nominal, -c / 2, lg, 0.0) for b in BACKENDS
    }
    _cases_agree(results)


CACHED_SI = {
    (name, b): CBFFilter(SingleIntegrator(2), input_set=U, mode="qp", backend=b)
    for name, U in INPUT_SETS.items()
    if U is not None
    for b in BACKENDS
}


@pytest.mark.parametrize("set_name", list(INPUT_SETS))
@pytest.mark.parametrize("mode", MODES)
@given(case=tube_cases())
def test_status_ok_means_the_cbf_inequality_holds(set_name, mode, case):
    _check_status_claims("closed_form", set_name, mode, case)


@pytest.mark.parametrize("backend", ["cvxopt", "cvxpy"])
@pytest.mark.parametrize("set_name", list(INPUT_SETS))
@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=25)  # the solvers agree with the closed form (tests above) anyway
@given(case=tube_cases())
def test_status_ok_means_the_cbf_inequality_holds_for_solvers(backend, set_name, mode, case):
    _check_status_claims(backend, set_name, mode, case)


def _check_status_claims(backend, set_name, mode, case):
    # Recompute L_f h + L_g h u + dh/dt + alpha(h) from the matrices of Eq. (22),
    # independently of the filter's own bookkeeping.
    x, t, u_nominal, tube = case
    filt = FILTERS[(set_name, mode, backend)]
    result = filt.filter_tube(x, t, u_nominal, tube)
    h = tube.value(x, t)
    dh_dx, dh_dt = tube.gradient(x, t)
    model = Unicycle()
    lg = dh_dx @ model.g(x)
    value = dh_dx @ (model.f(x) + model.g(x) @ result.u) + dh_dt + 2.0 * h
    assert result.constraint == pytest.approx(value, abs=1e-12)
    U = INPUT_SETS[set_name]
    if U is not None:
        assert U.contains(result.u, tol=1e-8)
    norm = float(np.linalg.norm(lg))
    c = -2.0 * h - dh_dt
    if result.status is FilterStatus.OK:
        assert value >= -FEASIBILITY_TOL * norm - 1e-12
    elif result.status is FilterStatus.RELAXED:
        # nothing allowed satisfies it: the best input-set point (or any u if L_g h = 0) fails
        best = (
            (U.support(lg) if U is not None and mode == "qp" else math.inf) if norm > 1e-12 else 0
        )
        assert best < c
        if U is not None and mode == "qp" and norm > 1e-12:
            # and the violation is minimal up to the documented margin
            assert lg @ result.u >= best - RELAX_MARGIN * norm - 1e-8 * norm
    else:
        assert result.status is FilterStatus.CLIPPED and mode == "project"


def test_cvxopt_backend_ignores_loose_global_options(capsys):
    # rps sets solvers.options (show_progress False, 1e-2 tolerances, few iterations) at import.
    from cvxopt import solvers

    saved = dict(solvers.options)
    solvers.options.clear()
    solvers.options.update(
        {"show_progress": True, "abstol": 1e-2, "reltol": 1e-2, "feastol": 1e-2, "maxiters": 1}
    )
    try:
        args = ([0, 0], [0.0, 0.0], -0.25, [1.0, 1.0], 0.0)  # u0 + u1 >= 0.5
        for mode in MODES:
            exact = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode=mode).filter(*args)
            got = CBFFilter(
                SingleIntegrator(2), input_set=HEXAGON, mode=mode, backend="cvxopt"
            ).filter(*args)
            np.testing.assert_allclose(got.u, exact.u, atol=1e-8)
            assert not got.fallback
    finally:
        solvers.options.clear()
        solvers.options.update(saved)
    assert capsys.readouterr().out == ""  # show_progress=True globally printed nothing


def test_solver_failure_falls_back_to_the_closed_form(monkeypatch):
    filt = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode="qp", backend="cvxopt")

    def broken(*args):
        raise ArithmeticError("singular KKT matrix")

    monkeypatch.setattr(filt._backend, "qp", broken)
    result = filt.filter([0, 0], [0.0, 0.0], -0.25, [1.0, 1.0], 0.0)
    exact = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode="qp").filter(
        [0, 0], [0.0, 0.0], -0.25, [1.0, 1.0], 0.0
    )
    assert result.fallback and result.backend == "closed_form"
    np.testing.assert_array_equal(result.u, exact.u)


def test_cvxpy_problems_are_dpp_and_solved_by_clarabel():
    backend = FILTERS[("box&wheels", "qp", "cvxpy")]._backend
    assert set(backend.problems) == {"halfspace", "qp", "project"}
    assert all(problem.is_dpp() for problem in backend.problems.values())
    FILTERS[("box&wheels", "qp", "cvxpy")].filter([0, 0, 0], [0.1, 0.0], -0.1, [1, 0, 0], 0.0)
    assert backend.problems["qp"].solver_stats.solver_name == "CLARABEL"
    # the per-call fast path hands the same canonical data to Clarabel directly
    import clarabel

    assert backend.fast and isinstance(backend.canonical["qp"].solver, clarabel.DefaultSolver)


@pytest.mark.parametrize("missing", ["cvxpy", "clarabel"])
def test_missing_cvxpy_or_clarabel_is_a_clear_error(monkeypatch, missing):
    monkeypatch.setitem(sys.modules, missing, None)  # makes `import <missing>` raise ImportError
    with pytest.raises(BackendUnavailableError, match="pip install cvxpy clarabel"):
        CBFFilter(Unicycle(), input_set=BOX, backend="cvxpy")


THREE_D = BoxInputSet([-1.0, -0.5, -2.0], [1.0, 0.5, 2.0])
# L_g h components in R^3: 0 or at least 0.01 in magnitude. With components near 1e-5 the
# unbounded QP of mode "project" asks for corrections of ~1e10 input units, where cvxopt's
# interior point stalls or not depending on the BLAS state of the process (it failed after the
# experiments tests had run, and passed alone): the filter then falls back, flagged, which
# test_cvxopt_retries_a_stalled_solve_with_a_rescaled_objective tests on purpose.
coefficient_3d = st.floats(-2, 2).map(lambda v: round(v, 2))
CACHED_3D = {
    (mode, b): CBFFilter(SingleIntegrator(3), input_set=THREE_D, mode=mode, backend=b)
    for mode in MODES
    for b in BACKENDS
}


@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=40)
@given(
    lg=st.tuples(coefficient_3d, coefficient_3d, coefficient_3d),
    c=st.floats(-3.0, 5.0),
    u_nominal=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
)
def test_backends_agree_in_three_dimensions(mode, lg, c, u_nominal):
    # m = 3: the closed form uses the general active-set enumeration
    results = {
        b: CACHED_3D[(mode, b)].filter([0, 0, 0], u_nominal, -c / 2, lg, 0.0) for b in BACKENDS
    }
    _cases_agree(results)


def test_cvxopt_retries_a_stalled_solve_with_a_rescaled_objective(monkeypatch):
    from stl_cbf.filter_backends import cvxopt_backend

    filt = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode="qp", backend="cvxopt")
    real_qp = filt._backend._qp
    scales = []

    def stalls_at_scale_one(P, q, G, h, options):
        scales.append(P[0, 0])
        if P[0, 0] == 1.0:  # what cvxopt does on ~1 in 70 box problems: 100 iterations, 'unknown'
            return {"status": "unknown", "x": q}
        return real_qp(P, q, G, h, options=options)

    monkeypatch.setattr(filt._backend, "_qp", stalls_at_scale_one)
    args = ([0, 0], [0.0, 0.0], -0.25, [1.0, 1.0], 0.0)
    result = filt.filter(*args)
    assert scales == list(cvxopt_backend.SCALES[:2])
    assert not result.fallback
    exact = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode="qp").filter(*args)
    np.testing.assert_allclose(result.u, exact.u, atol=1e-9)
    # stalling at every scale: the closed form's answer, flagged
    monkeypatch.setattr(filt._backend, "_qp", lambda P, q, G, h, options: {"status": "unknown"})
    result = filt.filter(*args)
    assert result.fallback and result.backend == "closed_form"
    np.testing.assert_array_equal(result.u, exact.u)


def _cvxpy_parameter_points(name, count, seed):
    """Random theta = (w, a, c) (or w alone for "project") where every problem is feasible."""
    # a . u >= c with c <= 0 contains u = 0, which is in every input set here: feasible.
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(count):
        w = rng.uniform(-0.5, 0.5, size=2) * [1.0, 6.0]
        if name == "project":
            points.append(w)
            continue
        a = rng.normal(size=2)
        points.append(np.concatenate([w, a / np.linalg.norm(a), [rng.uniform(-0.3, 0.0)]]))
    return points


@pytest.mark.parametrize("use_update", [True, False])
@pytest.mark.parametrize("name", ["halfspace", "qp", "project"])
def test_cvxpy_fast_path_equals_problem_solve(name, use_update):
    # The fast path (affine data map + clarabel.DefaultSolver, updated or rebuilt) against plain
    # problem.solve(solver=cp.CLARABEL) on the same DPP problem: both unpolished, to 1e-9.
    backend = CBFFilter(Unicycle(), input_set=HEXAGON, mode="qp", backend="cvxpy")._backend
    canonical = backend.canonical[name]
    canonical.use_update = use_update
    for theta in _cvxpy_parameter_points(name, 40, seed=3):
        fast = canonical.solve(theta)
        reference = backend.solve_with_cvxpy(name, theta)
        np.testing.assert_allclose(fast, reference, atol=1e-9, rtol=0, err_msg=str(theta))
    assert canonical.updates  # clarabel 0.11 allows data updates on these problems


@pytest.mark.parametrize("name", ["halfspace", "qp", "project"])
def test_cvxpy_affine_data_map_equals_cvxpys_canonical_data(name):
    # DPP: Clarabel's P, q, A, b are affine in theta, so the map read off at 0 and the unit
    # vectors reproduces cvxpy's get_problem_data at any other theta, up to float rounding.
    import cvxpy as cp
    import scipy.sparse

    backend = CACHED_3D[("qp", "cvxpy")]._backend  # m = 3: k = 7 (qp, halfspace) or 3
    canonical = backend.canonical[name]
    problem = backend.problems[name]
    rng = np.random.default_rng(7)
    for theta in rng.uniform(-2.0, 2.0, size=(5, canonical.k)):
        canonical.set_parameters(theta)
        data, _, _ = problem.get_problem_data(cp.CLARABEL, enforce_dpp=True)
        P, q, A, b = canonical.matrices(canonical.data(theta))
        np.testing.assert_allclose(P.toarray(), scipy.sparse.triu(data["P"]).toarray(), atol=1e-12)
        np.testing.assert_allclose(q, data["c"], atol=1e-12)
        np.testing.assert_allclose(A.toarray(), data["A"].toarray(), atol=1e-12)
        np.testing.assert_allclose(b, data["b"], atol=1e-12)
    # u is the canonical variable's slice at cvxpy's offset
    assert canonical.m == 3 and 0 <= canonical.offset <= canonical.n - 3


@pytest.mark.parametrize("mode", MODES)
def test_cvxpy_filter_with_and_without_the_fast_path_agree(mode):
    fast = CBFFilter(Unicycle(), input_set=HEXAGON, mode=mode, backend="cvxpy")
    slow = CBFFilter(Unicycle(), input_set=HEXAGON, mode=mode, backend="cvxpy")
    slow._backend.fast = False  # every call through problem.solve
    tube = ExpertTube(np.zeros((41, 3)), dt=0.25, rho=0.1, lipschitz=1.0, Q=Q_PAPER)
    rng = np.random.default_rng(11)
    for _ in range(20):
        x = np.array([*rng.uniform(-0.15, 0.15, size=2), rng.uniform(-3, 3)])
        u_nominal = [rng.uniform(-0.3, 0.3), rng.uniform(-2, 2)]
        a, b = fast.filter_tube(x, 1.0, u_nominal, tube), slow.filter_tube(x, 1.0, u_nominal, tube)
        assert a.status == b.status and not a.fallback and not b.fallback
        np.testing.assert_allclose(a.u, b.u, atol=1e-9, rtol=0)


def test_cvxpy_fast_path_unsolved_status_falls_back_to_the_closed_form():
    # One interior-point iteration cannot reach 1e-12 gaps: status MaxIterations, not Solved, so
    # the filter uses the closed form, flagged. (Settings reach Clarabel when a solver is built:
    # the rebuild path, forced here.)
    filt = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode="qp", backend="cvxpy")
    canonical = filt._backend.canonical["qp"]
    canonical.settings.max_iter = 1
    canonical.use_update = False
    args = ([0, 0], [0.0, 0.0], -0.25, [1.0, 1.0], 0.0)  # u0 + u1 >= 0.5
    result = filt.filter(*args)
    exact = CBFFilter(SingleIntegrator(2), input_set=HEXAGON, mode="qp").filter(*args)
    assert result.fallback and result.backend == "closed_form"
    np.testing.assert_array_equal(result.u, exact.u)
