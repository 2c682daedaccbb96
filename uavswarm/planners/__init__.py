"""Yardsticks for the learners: exact optimal coverage and classical multi-UAV planners, all
judged by the paper's metric (total actions in lock-step cycles).

```python
from uavswarm.task.maps import load_map
from uavswarm.planners import make_plan

plan = make_plan(load_map("9x9", n_uavs=3), "optimal")  # or greedy, partition, boustrophedon
plan.total_actions, plan.optimal, plan.actions
```

Modules: :mod:`~uavswarm.planners.core` (``make_plan``, ``Plan``), one per planner
(:mod:`~uavswarm.planners.optimal`, ``greedy``, ``partition``, ``boustrophedon``),
:mod:`~uavswarm.planners.bounds` (lower bounds), :mod:`~uavswarm.planners.flight` (walks flown in
lock-step), :mod:`~uavswarm.planners.plan_file` (``plan.json``), :mod:`~uavswarm.planners.bench`.
"""

from uavswarm.planners.core import PLANNERS, Plan, make_plan
from uavswarm.planners.flight import OBJECTIVES
from uavswarm.planners.plan_file import PlanFileError, load_plans, read_plan, write_plan

__all__ = ["OBJECTIVES", "PLANNERS", "Plan", "PlanFileError", "load_plans", "make_plan", "read_plan", "write_plan"]
