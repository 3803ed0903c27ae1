"""run_patrol_trial: one patrol trial, exactly patrol.py's rps loop, for campaigns and tests.

``feasible_instance(params)`` draws the instance of ``params.instance_seed``: the first draw
(attempt 0, 1, ...) for which every robot gets a demonstration from its requested start pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stl_cbf import ScenarioError
from stl_cbf.patrol.controller import PatrolController
from stl_cbf.patrol.instance import PatrolInstance, generate
from stl_cbf.patrol.parameters import PatrolParameters
from stl_cbf.patrol.planner import PlanningError, plan_all
from stl_cbf.patrol.record import PatrolRecord
from stl_cbf.robotarium import make_robotarium

MAX_ATTEMPTS = 60


def feasible_instance(params: PatrolParameters) -> tuple[PatrolInstance, int]:
    """The first draw of ``params.instance_seed`` that the planner solves, and its attempt.

    Raises:
        PlanningError: If none of ``MAX_ATTEMPTS`` draws is solved (too many robots or discs
            for the windows).
    """
    last = None
    for attempt in range(MAX_ATTEMPTS):
        try:
            instance = generate(params, attempt)
            poses = instance.initial_poses()
            plan_all(instance, params, instance.specs(), poses, strict=params.strict_separation)
        except ScenarioError as exc:  # no room for every point, or no demonstration
            last = exc
            continue
        return instance, attempt
    raise PlanningError(
        f"instance seed {params.instance_seed}: no feasible draw in {MAX_ATTEMPTS} attempts "
        f"(last: {last}); use fewer robots or discs, or longer windows"
    )


def run_patrol_trial(
    params: PatrolParameters, robotarium: Any, instance: PatrolInstance | None = None
) -> PatrolRecord:
    """Run one patrol trial: controller, Robotarium, the loop of patrol.py, the record.

    Args:
        params: The trial's parameters.
        robotarium: The module ``rps.robotarium`` (or ``rps_shim.robotarium``).
        instance: A given instance; None: :func:`feasible_instance`.
    """
    attempt = 0
    if instance is None:
        instance, attempt = feasible_instance(params)
    controller = PatrolController(instance, params, attempt)
    r = make_robotarium(
        robotarium.Robotarium,
        controller.initial_poses(),
        show_figure=params.show_figure,
        sim_in_real_time=params.sim_in_real_time,
        skip_initialization=params.skip_initialization,
    )
    ids = np.arange(instance.n_robots)
    x = r.get_poses()
    for k in range(controller.n_steps):
        dxu = controller.step(x, k * controller.dt)
        r.set_velocities(ids, dxu)
        r.step()
        x = r.get_poses()
    flavour = getattr(robotarium, "__name__", "rps").split(".")[0]
    return controller.finish(x, r, rps=flavour)
