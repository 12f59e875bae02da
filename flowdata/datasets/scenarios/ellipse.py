"""Scenario (b) "ellipse" (paper, section "Elongated Robots"): a free ellipse with a = 1.3 um,
b = r^1.5 / sqrt(a) at orientations 90, 45 and 0 deg, and a free circle r = 1 um at the same
position, each with its state 5 ms earlier. The plan's texts go into the sidecar and into no
cache key."""

from __future__ import annotations

import math

from flowdata.vessels.straight import RADIUS

from .tasks import BodySpec, ScenarioPlan, Task, motion_pair_task, specs_to_json

ELLIPSE_D = 8.0
ELLIPSE_Y = 1.86
ELLIPSE_U = 1000.0
ELLIPSE_A = 1.3
ELLIPSE_B = RADIUS ** 1.5 / math.sqrt(ELLIPSE_A)


def plan_ellipse() -> ScenarioPlan:
    cases = []
    for deg in (90, 45, 0):
        cases.append((f"ellipse_{deg}", [BodySpec("ellipse", 0.0, ELLIPSE_Y, math.radians(deg),
                                                  size=(ELLIPSE_A, ELLIPSE_B))]))
    cases.append(("circle", [BodySpec("circle", 0.0, ELLIPSE_Y, 0.0)]))
    tasks = tuple(Task(c, motion_pair_task, ("ellipse", c, specs_to_json(s), ELLIPSE_D,
                                             ELLIPSE_U)) for c, s in cases)
    meta = {"description": "Elongated robot (paper, section 'Elongated Robots'): a free "
                           "ellipse a = 1.3 um, b = r^1.5 / sqrt(a) at orientations 90, 45 "
                           "and 0 deg, and a free circle r = 1 um at the same position; "
                           "states at t = -5 ms and t = 0.",
            "choices": {
                "ellipse": f"a = {ELLIPSE_A} um, b = r^(3/2)/sqrt(a) = {ELLIPSE_B:.6f} um "
                           "(paper: the cross-section of the prolate spheroid with the "
                           "sphere's volume); 128 nodes; front = the semi-major axis; "
                           "orientation = angle of the front from +x at t = 0",
                "vessel": f"d = {ELLIPSE_D} um, u = {ELLIPSE_U} um/s (the paper gives no "
                          "coordinates)",
                "position": f"x_c = 0, y_c = {ELLIPSE_Y} um (rp = "
                            f"{ELLIPSE_Y / (ELLIPSE_D / 2 - RADIUS):.3f}): placed so that the "
                            "circle's speed error with the paper's estimators is near the "
                            "paper's -2.0 % (scan over d = 6, 8, 10 and rp; d = 8, rp 0.6-0.65 "
                            "gives -3 .. 0 %). A circle in a straight vessel rotates rigidly "
                            "with its pattern, so its 5 ms pattern-shift angular velocity is "
                            "exact to the noise-free pattern (error ~0, not the paper's "
                            "-3.0 %) at every position",
                "states": "t = -5 ms from backward quasi-static integration (RK45), t = 0 the "
                          "chosen configuration"},
            "geometry": {"ellipse_a": ELLIPSE_A, "ellipse_b": ELLIPSE_B, "circle_radius": RADIUS,
                         "d": ELLIPSE_D, "u": ELLIPSE_U, "x_c": 0.0, "y_c": ELLIPSE_Y,
                         "orientations_deg": [90, 45, 0]}}
    return ScenarioPlan("ellipse", tasks, meta)
