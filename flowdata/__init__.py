"""flowdata: quasi-static 2D Stokes flow around free robots in vessels, and stored solutions.

Units: micrometres, micrometres per second, pascal seconds; stresses come out in pascals.
See ``../shared/DESIGN.md`` (flow problem, angle and stress-sign conventions) and
``flowdata/README.md`` (method, validation, stored schema).

Public API: ``solve_vessel`` (one geometry), ``solve_boundaries`` (general bodies and walls),
``load`` (stored sample set), ``generate`` (regenerate it), ``load_sensitivities`` (stored
derivatives of the patterns in rp and d, ``flowdata.sensitivities``), ``solve_scene`` (several
bodies in a straight vessel), ``read_scenario`` / ``generate_scenario`` / ``SCENARIOS`` (the
paper's generalization scenarios, ``flowdata.scenarios``), ``CurvedVessel`` /
``solve_curved`` (the finite curved vessel with a bump, ``flowdata.channel``).
"""

__version__ = "0.1.0"

from .channel import PAPER_VESSEL, CurvedVessel, solve_curved  # noqa: E402
from .dataset import DatasetError, SampleSet, load  # noqa: E402
from .scenario_store import ScenarioError, read_scenario  # noqa: E402
from .scene import StraightVessel, solve_scene  # noqa: E402
from .sensitivities import SensitivityError, SensitivitySet, load_sensitivities  # noqa: E402
from .vessel import (  # noqa: E402
    FINE,
    PRODUCTION,
    Resolution,
    SolveError,
    VesselSolution,
    solve_vessel,
)


def __getattr__(name):  # the scenario registry loads on first use (it imports every plan)
    if name in ("SCENARIOS", "generate_scenario"):
        from . import scenarios

        return getattr(scenarios, name)
    raise AttributeError(f"module 'flowdata' has no attribute {name!r}")


__all__ = ["solve_vessel", "Resolution", "PRODUCTION", "FINE", "VesselSolution", "load",
           "SampleSet", "DatasetError", "SolveError", "load_sensitivities", "SensitivitySet",
           "SensitivityError", "read_scenario", "ScenarioError", "generate_scenario",
           "SCENARIOS", "solve_scene", "StraightVessel", "CurvedVessel", "PAPER_VESSEL",
           "solve_curved", "__version__"]
