"""flowdata: quasi-static 2D Stokes flow around free robots in vessels, and stored solutions.

Units: micrometres, micrometres per second, pascal seconds; stresses come out in pascals.
See ``../shared/DESIGN.md`` (flow problem, angle and stress-sign conventions) and
``flowdata/README.md`` (method, validation, stored schema).

Sub-packages, bottom up (a module imports its own sub-package and those below it,
``tests/test_layers.py``):

* ``flowdata.bie``: boundary-integral kernels, quadrature, bodies and the solver;
* ``flowdata.vessels``: the straight vessel (``solve_vessel``), scenes of several bodies
  (``solve_scene``) and the curved vessel (``solve_curved``);
* ``flowdata.sphere``: the room of the 3D solver (empty until it lands);
* ``flowdata.datasets``: the stored sample set (``load``; its pipeline ``generate``, from
  ``flowdata.datasets.generate``), the pattern sensitivities
  (``load_sensitivities``) and the scenarios (``read_scenario``, ``SCENARIOS``,
  ``generate_scenario``);
* ``flowdata.fourier``, ``flowdata.plot``, ``flowdata.cli``: features, figures, commands.

Public API here: the names of ``__all__``.
"""

__version__ = "0.1.0"

from flowdata.datasets.samples import DatasetError, SampleSet, load  # noqa: E402
from flowdata.datasets.scenarios.store import ScenarioError, read_scenario  # noqa: E402
from flowdata.datasets.sensitivities import (  # noqa: E402
    SensitivityError,
    SensitivitySet,
    load_sensitivities,
)
from flowdata.vessels.curved import PAPER_VESSEL, CurvedVessel, solve_curved  # noqa: E402
from flowdata.vessels.scene import StraightVessel, solve_scene  # noqa: E402
from flowdata.vessels.straight import (  # noqa: E402
    FINE,
    PRODUCTION,
    Resolution,
    SolveError,
    VesselSolution,
    solve_vessel,
)


def __getattr__(name):  # the scenario registry loads on first use (it imports every plan)
    if name in ("SCENARIOS", "generate_scenario"):
        from flowdata.datasets import scenarios

        return getattr(scenarios, name)
    if name == "generate":  # the stored sample set's pipeline (the sidecar's "generator")
        from flowdata.datasets.generate import generate

        return generate
    raise AttributeError(f"module 'flowdata' has no attribute {name!r}")


__all__ = ["solve_vessel", "Resolution", "PRODUCTION", "FINE", "VesselSolution", "load",
           "generate",
           "SampleSet", "DatasetError", "SolveError", "load_sensitivities", "SensitivitySet",
           "SensitivityError", "read_scenario", "ScenarioError", "generate_scenario",
           "SCENARIOS", "solve_scene", "StraightVessel", "CurvedVessel", "PAPER_VESSEL",
           "solve_curved", "__version__"]
