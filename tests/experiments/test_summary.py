"""Per-trial criteria and the table, on hand-built records with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.stats import clopper_pearson_upper
from experiments.summary import TrialMetrics, summarize, trial_metrics


def _record(h, oa, path, rho_at_queries, goal_reached=False, robotarium=None, tolerance=0.2):
    from stl_cbf.maze.record import TrialRecord

    k = len(h)
    rec = TrialRecord.empty(k, 5)
    rec.t[:] = np.arange(k) * 0.033
    rec.h[:] = h
    rec.oa[:] = oa
    rec.path_distance[:] = path
    for step, value in rho_at_queries.items():
        rec.query[step] = True
        rec.rho[step] = value
    rec.metadata = {
        "goal_reached": goal_reached,
        "params": {"goal_tolerance": tolerance},
        "robotarium": robotarium or {"collisions": 0, "boundary": 0, "actuator": 0},
    }
    return rec


def test_a_clean_trial_passes_everything():
    nan = math.nan
    rec = _record(
        h=[nan, 0.04, 0.0, 0.01],
        oa=[0.2, 0.1, 0.05, 0.3],
        path=[1.0, 0.6, 0.3, 0.19],
        rho_at_queries={0: 0.2, 2: 0.0},
    )
    m = trial_metrics(rec, 3)
    # h = 0 and rho = 0 are allowed (>= 0); NaN h (ego holding, no tube) is not a step with a tube
    assert (m.rho_ok, m.h_ok, m.oa_ok, m.final_path_ok) == (True, True, True, True)
    assert m.queries == 2 and m.steps == 4 and m.min_h == 0.0 and m.min_rho == 0.0
    assert m.sim_time == pytest.approx(4 * 0.033)
    assert m.final_path_distance == 0.19 and m.events == 0


@pytest.mark.parametrize(
    ("changes", "failed"),
    [
        ({"h": [0.1, -1e-9, 0.1, 0.1]}, "h_ok"),  # any negative barrier value
        ({"oa": [0.2, 0.0, 0.2, 0.2]}, "oa_ok"),  # OA must be strictly positive
        ({"rho_at_queries": {0: 0.2, 2: -0.001}}, "rho_ok"),
        ({"rho_at_queries": {0: math.nan}}, "rho_ok"),  # a query without robustness
        ({"rho_at_queries": {}}, "rho_ok"),  # no query at all
        ({"path": [1.0, 0.6, 0.3, 0.21]}, "final_path_ok"),
    ],
)
def test_each_criterion_fails_on_its_own(changes, failed):
    args = {
        "h": [0.1] * 4,
        "oa": [0.2] * 4,
        "path": [1.0, 0.6, 0.3, 0.1],
        "rho_at_queries": {0: 0.2, 2: 0.1},
        **changes,
    }
    m = trial_metrics(_record(**args), 0)
    flags = {"rho_ok": m.rho_ok, "h_ok": m.h_ok, "oa_ok": m.oa_ok, "final_path_ok": m.final_path_ok}
    assert [name for name, ok in flags.items() if not ok] == [failed]


def test_a_trial_stopped_at_its_goal_ends_within_the_tolerance():
    # run_trial stops on the step where P <= goal_tolerance without recording it
    rec = _record([0.1] * 3, [0.2] * 3, [0.5, 0.3, 0.21], {0: 0.2}, goal_reached=True)
    assert trial_metrics(rec, 0).final_path_ok
    loose = _record(
        [0.1] * 3, [0.2] * 3, [0.5, 0.3, 0.31], {0: 0.2}, goal_reached=True, tolerance=0.3
    )
    assert not trial_metrics(loose, 0).final_path_ok  # a 0.3 m tolerance proves nothing


def test_table_rows_and_bounds():
    ok = TrialMetrics(
        index=0, ran=True, rho_ok=True, h_ok=True, oa_ok=True, goal_reached=True, final_path_ok=True
    )
    collided = TrialMetrics(
        index=1,
        ran=True,
        rho_ok=True,
        h_ok=True,
        oa_ok=True,
        goal_reached=True,
        final_path_ok=True,
        collisions=3,
    )
    raised = TrialMetrics(index=2, ran=False, error="RuntimeError: x")
    summary = summarize([ok, collided, raised], expected=3)
    rows = {row["key"]: row for row in summary.rows}
    assert rows["h_ok"]["satisfied"] == 2 and rows["h_ok"]["failures"] == 1  # the raised trial
    assert rows["no_events"]["satisfied"] == 1 and rows["all_ok"]["satisfied"] == 1
    assert rows["all_ok"]["upper_bound"] == clopper_pearson_upper(2, 3)
    assert summary.events["collisions"] == 3 and summary.events["trials_collisions"] == 1
    assert summary.errored == 1
    md = summary.markdown()
    assert "| h(x(t),t) >= 0 at every step | 2/3 | 0.667 | 1 |" in md
    assert "(1 raised an exception, counted as failures)" in md
    assert (
        summary.csv().splitlines()[0]
        == "criterion,trials,satisfied,fraction,failures,upper_bound_95"
    )


def test_unknown_event_counts_do_not_count_as_clean():
    unknown = TrialMetrics(index=0, ran=True, collisions=-1, boundary=0, actuator=0)
    rows = {row["key"]: row for row in summarize([unknown]).rows}
    assert rows["no_events"]["satisfied"] == 0


def test_the_summary_counts_the_controllers_guarantee_counts():
    # two lists by necessity (table and plot must not import the controller); they must agree
    from experiments.summary import STAGE_COUNTS
    from stl_cbf.maze.controller import GUARANTEE_COUNTS

    assert STAGE_COUNTS == GUARANTEE_COUNTS
