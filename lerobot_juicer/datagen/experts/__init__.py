"""Scripted experts for every task: `pick_and_insert/` (one module per phase, `make_expert` and the
per-task registry), composed from the shared 6-DoF primitives (`primitives/`); `peg_waypoints` is the
quickstart's planner-free peg expert."""
