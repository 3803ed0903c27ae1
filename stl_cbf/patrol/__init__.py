"""The patrol scenario: N robots on the Robotarium, each with its own text STL task.

Robot i must visit region A_i within [a, b] s, then region B_i within [c, d] s, and always stay
out of the keep-out discs and inside the arena, e.g.
``F[0,20](in_A) & F[20,40](in_B) & G[0,40](!keep_out & arena)`` (parsed by ``stl_cbf.parse``).
One demonstration per robot comes from a grid planner with timing (``planner``); the tube CBF of
each robot and the other robots as moving discs are filtered in one QP per robot
(``controller``). Built from ``stl_cbf``'s public API only (docs/patrol.md lists the names).

Modules: ``instance`` (regions, specs, TOML, seeded generator), ``planner`` (demonstrations),
``controller`` (the per-step control law), ``record`` (the trial log and its verdicts),
``trial`` (the rps loop of patrol.py for campaigns). Python 3.10, numpy only; never imports rps.
"""
