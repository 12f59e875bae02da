"""The plan of scenario (a) "curved" (paper, section "Curved Vessels"): a free robot carried
through the curved vessel of ``flowdata.vessels.curved``, integrated (or replayed) by
``curved_path`` first, one task per stored state; and the sidecar's descriptive texts
(``DESCRIPTION``, ``CHOICES``). The texts are not in any cache key: the tasks' module,
``curved_path``, does not import this one.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from flowdata.vessels.curved import EMPTY_PRODUCTION, PAPER_VESSEL, CurvedVessel, EmptyResolution
from flowdata.vessels.straight import PRODUCTION, Resolution

from .curved_path import (
    ATOL,
    DT_STORE,
    MAX_STEP,
    RTOL,
    T_END,
    cache_key,
    curved_path,
    curved_settings,
    curved_state_task,
)
from .tasks import ScenarioPlan, Task

__all__ = ["plan_curved", "DESCRIPTION", "CHOICES"]

DESCRIPTION = ("Free circular robot (r = 1 um) carried through a finite curved vessel with a "
               "bump (paper, section 'Curved Vessels'), u = 1000 um/s at the inlet; "
               "quasi-static RK45 path, states every 0.5 ms")

CHOICES = {
    "diameter": "d = 8 um nominal (a capillary a few robot diameters wide, inside the stored "
                "set's range 5-10 um)",
    "inlet": "straight inlet from x = -40 um (5 d before the robot's start): fully developed "
             "Poiseuille u = 1000 um/s imposed on the inlet cross-section",
    "start": "robot centre at (0, -1.5) um, front along +x: below the axis, on the bump's "
             "side; it moves straight for about 31 ms (paper: about 30 ms), is lifted over "
             "the bump's tip (x = 35 um) at 42.5 ms with a smallest robot-wall gap of 0.97 um "
             "and set down again by about 50 ms (paper: the bump during 35-55 ms)",
    "bump": "lower wall y = -d/2 + h_b exp(1 - 1/(1 - xi^2)), xi = (x - 35)/1.41, h_b = 1 um: "
            "compactly supported and C-infinity (joins the straight wall without a jump of any "
            "derivative), tip radius of curvature w_b^2 / (2 h_b) = 0.99 um, about the robot's "
            "radius (paper: a bump with radius of curvature similar to the robot size)",
    "bend": "circular bend from x = 47 um, centreline radius 30 um (30x the robot radius: "
            "'gradual curvature, large compared to the robot'), 70 deg counterclockwise; the "
            "robot enters it at 57 ms and is 63 deg into it at 100 ms (paper: gently curved "
            "section after about 60 ms)",
    "outlet": "straight outlet 40 um (5 d) after the bend, Poiseuille at the inlet's flux "
              "imposed on the outlet cross-section in its own frame; the paper's zero-pressure "
              "outlet differs by modes that decay like exp(-4.2 s/d); lengthening the outlet "
              "by 5 d changes the robot's motion in the bend by 9e-10 (README 'Curved "
              "vessel')",
    "panels": "every piece junction (bump ends, bend ends, corners) is a panel break; panels "
              "graded by distance to the robot (0.6x, at most 0.75 d, at most 0.35 um on the "
              "bump); empty vessel (the background flow) at 0.5 d panels, 0.2 um on the bump, "
              "8 dyadic refinements towards each corner",
    "integration": "quasi-static, scipy RK45, rtol 1e-06, atol 1e-06 (um, rad), max step 5 ms, "
                   "t = 0-100 ms; states stored every 0.5 ms from the dense output, each "
                   "solved afresh",
    "angle": "angle = orientation of the robot's front, integrated from omega (starts at 0)",
    "truth": "wall_direction: centre to the nearest point of either wall (cross-sections "
             "excluded); local_diameter: chord through the centre along that direction, wall "
             "to wall; contact_radius: 1 um (circle)",
}


def plan_curved(vessel: CurvedVessel = PAPER_VESSEL, resolution: Resolution = PRODUCTION,
                empty_resolution: EmptyResolution = EMPTY_PRODUCTION, t_end: float = T_END,
                dt_store: float = DT_STORE, cache_dir: str | None = None):
    """The ``flowdata.datasets.scenarios`` plan of scenario (a) (the registry's ``curved``: the
    paper's vessel and settings); integrates (or replays) the path first (``curved_path``,
    its cache in ``cache_dir``)."""
    states, stats = curved_path(vessel, resolution, empty_resolution, t_end, dt_store,
                                None if cache_dir is None else str(cache_dir))
    setup = {"vessel": asdict(vessel), "resolution": asdict(resolution),
             "empty_resolution": asdict(empty_resolution)}
    tasks = tuple(Task("robot", curved_state_task, s + (setup,)) for s in states)
    walls = vessel.polylines(1500)
    meta = {"description": DESCRIPTION,
            "choices": CHOICES,
            "settings": curved_settings(vessel, resolution, empty_resolution, t_end, dt_store),
            "integrator": {"method": "RK45", "rtol": RTOL, "atol": ATOL,
                           "max_step": MAX_STEP, "steps": stats["steps"],
                           "t_final": stats["t_final"]},
            "walls": {k: np.round(v, 10).tolist() for k, v in walls.items()},
            "caps": {"inlet": [[vessel.x_in, -0.5 * vessel.d], [vessel.x_in, 0.5 * vessel.d]],
                     "outlet": [(vessel.outlet_center - 0.5 * vessel.d
                                 * vessel.outlet_normal).tolist(),
                                (vessel.outlet_center + 0.5 * vessel.d
                                 * vessel.outlet_normal).tolist()]}}
    # the rows depend on flowdata.vessels.curved and this module too: their settings and sources
    # are in cache_key
    return ScenarioPlan("curved", tasks, meta,
                        key_extra=cache_key(vessel, resolution, empty_resolution, t_end,
                                            dt_store))
