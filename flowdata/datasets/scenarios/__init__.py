"""The paper's scenarios of section "Generalizations", computed and stored.

* ``tasks``: what a scenario computes (bodies, scenes, rows, trajectories, task functions);
* ``ellipse``, ``cells``, ``group``, ``locomotion``, ``curved``: one module per plan (its
  tasks, its sidecar's description and choices); ``curved_path``: the curved vessel's
  integrated path and per-state task;
* ``registry``: ``SCENARIOS[name]`` -> the plan; ``pipeline``: ``flowdata scenario NAME``
  (``generate_scenario``, resumable through ``reprokit.tasks``);
* ``store``: the stored scenario files and their typed reader (``read_scenario``).
"""

from reprokit.lazy import lazy_exports

from .store import ScenarioError, read_scenario

#: Names loaded on first use: the registry imports every plan, the pipeline the runner.
_LAZY = {"SCENARIOS": "registry", "plan_scenario": "registry",
         "generate_scenario": "pipeline", "compute_scenario": "pipeline",
         "compute_plan": "pipeline", "scenario_cache_key": "pipeline",
         "validate_scenario_options": "pipeline", "ScenarioPlan": "tasks", "Task": "tasks",
         "TaskResult": "tasks", "BodySpec": "tasks"}


__getattr__, __dir__ = lazy_exports(__name__, {n: f".{m}" for n, m in _LAZY.items()})

__all__ = ["read_scenario", "ScenarioError", *_LAZY]
