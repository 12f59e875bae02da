"""Scenario (d) "group" (paper, section "Vessels With Multiple Robots"): four free robots
solved together in a 9 um vessel, and each alone at the same position, each with its state 5
ms earlier. The plan's texts go into the sidecar and into no cache key."""

from __future__ import annotations

from flowdata.vessels.straight import RADIUS

from .tasks import BodySpec, ScenarioPlan, Task, motion_pair_task, specs_to_json

GROUP_D = 9.0
GROUP_U = 1000.0
GROUP_ROBOTS = ((1.75, -2.498), (0.0, -0.98), (-2.0, 0.17), (-1.45, 2.42))


def plan_group() -> ScenarioPlan:
    specs = [BodySpec("circle", x, y, 0.0) for x, y in GROUP_ROBOTS]
    tasks = [Task("group", motion_pair_task, ("group", "group", specs_to_json(specs), GROUP_D,
                                              GROUP_U))]
    for k, sp in enumerate(specs, start=1):
        tasks.append(Task(f"alone_{k}", motion_pair_task,
                          ("group", f"alone_{k}", specs_to_json([sp]), GROUP_D, GROUP_U)))
    rp = [abs(y) / (GROUP_D / 2 - RADIUS) for _, y in GROUP_ROBOTS]
    meta = {"description": "Four free robots close together in a small vessel (paper, "
                           "section 'Vessels With Multiple Robots'), numbered 1-4 from bottom "
                           "to top (body index k - 1 in case 'group'), and each alone at the "
                           "same position (cases 'alone_k'); states at t = -5 ms and t = 0.",
            "choices": {
                "vessel": f"d = {GROUP_D} um, u = {GROUP_U:g} um/s: of the scanned diameters "
                          "(6, 7, 8, 9, 10 um, rp from 0.05 or 0.1 to 0.9) the smallest where "
                          "a robot alone reaches the paper's -40 % speed error (near the "
                          "axis: -39 % at rp 0.05; the lowest at d = 7 is -25 %, at d = 8 "
                          "-11 %, d = 6 is positive) and four robots fit across",
                "robots": "centres (x, y) um = " + ", ".join(f"({x}, {y})" for x, y in
                                                            GROUP_ROBOTS)
                          + " (rp = " + ", ".join(f"{r:.3f}" for r in rp) + "); heights "
                          "from a scan of the robot alone at d = 9 (speed error vs rp: -39 % "
                          "at 0.05, -24 % near 0.28, -1.2 % at 0.70, +3.0 % at 0.75) to land "
                          "near the paper's alone values -0.04, -24, -40, -2.0 %; axial "
                          "offsets give surface gaps of about 0.3 um between neighbours "
                          "(2-3, 3-4, 1-2), and each faster robot is placed ahead of its "
                          "slower neighbour so that the 5 ms backward motion separates "
                          "them",
                "states": "t = -5 ms from backward quasi-static integration of all four "
                          "(group) or of the robot alone, t = 0 the chosen configuration"},
            "geometry": {"d": GROUP_D, "u": GROUP_U, "robots": [list(p) for p in GROUP_ROBOTS],
                         "radius": RADIUS}}
    return ScenarioPlan("group", tuple(tasks), meta)
