"""The registry of the stored scenarios: ``SCENARIOS[name]`` is a function of no arguments
that returns the scenario's ``ScenarioPlan`` (its tasks and sidecar meta)."""

from __future__ import annotations

from .cells import plan_cells
from .curved import plan_curved
from .ellipse import plan_ellipse
from .group import plan_group
from .locomotion import plan_locomotion
from .tasks import ScenarioPlan

__all__ = ["SCENARIOS", "plan_scenario"]

SCENARIOS: dict = {"ellipse": plan_ellipse, "cells": plan_cells, "group": plan_group,
                   "locomotion": plan_locomotion,
                   "curved": plan_curved}


def plan_scenario(name: str) -> ScenarioPlan:
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(sorted(SCENARIOS))}")
    plan = SCENARIOS[name]()
    if not isinstance(plan, ScenarioPlan):
        raise TypeError(f"SCENARIOS[{name!r}] must return a ScenarioPlan")
    return plan
