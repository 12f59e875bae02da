"""Scenario (e) "locomotion" (paper, section "Locomotion"): a circle with treadmill slip B_1
sin(theta - angle): static cases at one geometry and k x the intended B_1, the two-
measurement protocol (2x for T, then 0.5x for T, extrapolated to zero) and the switch-off
protocol, for windows T = 5 and 20 ms. The plan's texts go into the sidecar and into no
cache key."""

from __future__ import annotations

import math

from flowdata.vessels.straight import RADIUS

from .tasks import BodySpec, ScenarioPlan, Task, protocol_task, specs_to_json, static_task

LOCO_D = 6.0
LOCO_U = 1000.0
LOCO_Y = -1.0
LOCO_ANGLE = 0.5 * math.pi
LOCO_B1 = 100.0
LOCO_SCALES = (0.0, 0.5, 1.0, 2.0)
LOCO_WINDOWS = (5e-3, 20e-3)
LOCO_STEP = 0.5e-3


def _loco_robot(actuation: float = LOCO_B1) -> BodySpec:
    return BodySpec("circle", 0.0, LOCO_Y, LOCO_ANGLE, actuation=actuation)


def plan_locomotion() -> ScenarioPlan:
    robot = _loco_robot()
    tasks = []
    for sc in LOCO_SCALES:
        case = f"static_x{sc:g}"
        tasks.append(Task(case, static_task, ("locomotion", case,
                                              specs_to_json([_loco_robot(LOCO_B1 * sc)]),
                                              LOCO_D, LOCO_U)))
    for T in LOCO_WINDOWS:
        ms = f"{T * 1e3:g}ms"
        tasks.append(Task(f"two_step_{ms}", protocol_task,
                          ("locomotion", f"two_step_{ms}", specs_to_json([robot]), LOCO_D,
                           LOCO_U, T, [2.0, 0.5], LOCO_STEP)))
        tasks.append(Task(f"switch_off_{ms}", protocol_task,
                          ("locomotion", f"switch_off_{ms}", specs_to_json([robot]), LOCO_D,
                           LOCO_U, T, [0.0, 0.0], LOCO_STEP)))
    meta = {"description": "Locomoting robot (paper, section 'Locomotion'): a circle with "
                           "treadmill slip s = B_1 sin(theta - angle) (theta polar angle, "
                           "angle its front; a 2D squirmer swimming toward its front at "
                           "B_1/2 in free space). Cases static_x<k>: the t = 0 geometry at "
                           "k x the intended B_1 (0: passive). two_step_<T>: 2x for T, then "
                           "0.5x for T (the extrapolation protocol), states every 0.5 ms; "
                           "switch_off_<T>: locomotion off for 2T from the same start; every "
                           "actuated trajectory case has a companion <case>_passive with "
                           "the passive solve at each state's geometry (the truth the "
                           "extrapolated or switched-off stresses are compared with).",
            "choices": {
                "vessel": f"d = {LOCO_D} um, u = {LOCO_U:g} um/s (the paper's example "
                          "vessel)",
                "start": f"robot centre (0, {LOCO_Y}) um (rp = "
                         f"{abs(LOCO_Y) / (LOCO_D / 2 - RADIUS):.2f}), front angle "
                         f"{LOCO_ANGLE:.6f} rad (pi/2: swimming across the flow toward "
                         "the axis) at t = 0: midway between axis and wall, so that "
                         "both the passive rotation (clockwise, about 100 rad/s) and the "
                         "swimming move the geometry; with the front first pointing at "
                         "the axis the robot stays clear of the walls over the 40 ms of "
                         "the longest protocol (front angle 0 turned it into the wall)",
                "actuation": f"intended B_1 = {LOCO_B1:g} um/s: free-space swimming speed "
                             f"B_1/2 = {LOCO_B1 / 2:g} um/s (5 % of the flow; tens of um/s "
                             "is typical of propelled micro-robots), slip traction "
                             f"2 mu B_1 / a = {2e-3 * LOCO_B1:.2g} Pa; at the start geometry the "
                             "1x slip changes the pattern by 28 % of its RMS (0.8-3.9 Pa in "
                             "the paper's example), so locomotion visibly changes it",
                "protocol": "the paper's: measure at 2x and 0.5x the intended actuation and "
                            "extrapolate linearly to zero, f_0 = (4 f_0.5 - f_2) / 3; windows "
                            "T = 5 and 20 ms; states every 0.5 ms; the boundary instant T "
                            "is stored in both windows (two states with the same time)",
                "switch_off": "passive for 2T (the same total time as the two windows; its "
                              "first T is one window of the same length)",
                "motion": "quasi-static RK45 integration (rtol 1e-6) of (x, y, angle); the "
                          "slip turns with the robot"},
            "geometry": {"d": LOCO_D, "u": LOCO_U, "start": [0.0, LOCO_Y, LOCO_ANGLE],
                         "b1_intended": LOCO_B1, "scales": list(LOCO_SCALES),
                         "windows_s": list(LOCO_WINDOWS), "step_s": LOCO_STEP,
                         "radius": RADIUS}}
    return ScenarioPlan("locomotion", tuple(tasks), meta)
