"""Scenario (c) "cells" (paper, section "Vessels With Cells Near the Robot"): a robot between
two bullet-shaped red cells (spaced for hematocrit 0.25), and the same robot position
without the cells, each with its state 5 ms earlier. The plan's texts go into the sidecar
and into no cache key."""

from __future__ import annotations

import math

import numpy as np

from .tasks import BodySpec, ScenarioPlan, Task, motion_pair_task, red_cell, specs_to_json

CELLS_D = 6.0
CELL_SPEED = 1000.0
HEMATOCRIT = 0.25
CELL_VOLUME = 90.0
CELL_SPACING = CELL_VOLUME / (HEMATOCRIT * math.pi * (CELLS_D / 2) ** 2)  # 12.732 um
CELLS_ROBOT = (1.2, 0.93)
CELLS_U_ALONE = 1000.0


def _cells_specs(x_r: float, y_r: float, with_cells: bool = True) -> list:
    robot = BodySpec("circle", x_r, y_r, 0.0)
    if not with_cells:
        return [robot]
    v = (CELL_SPEED, 0.0, 0.0)
    return [BodySpec("cell", -0.5 * CELL_SPACING, 0.0, 0.0, role="cell", free=False,
                     velocity=v, size=()),
            BodySpec("cell", 0.5 * CELL_SPACING, 0.0, 0.0, role="cell", free=False,
                     velocity=v, size=()),
            robot]


def plan_cells() -> ScenarioPlan:
    x_r, y_r = CELLS_ROBOT
    tasks = (Task("with_cells", motion_pair_task,
                  ("cells", "with_cells", specs_to_json(_cells_specs(x_r, y_r)), CELLS_D, None)),
             Task("no_cells", motion_pair_task,
                  ("cells", "no_cells", specs_to_json(_cells_specs(x_r, y_r, False)), CELLS_D,
                   CELLS_U_ALONE)))
    cell = red_cell()
    V, A = cell.volume_area()
    xs = cell.points(np.linspace(0.0, 2.0 * np.pi, 4001))[0][:, 0]
    length = float(xs.max() - xs.min())
    meta = {"description": "Robot between two bullet-shaped red cells (paper, section 'Vessels "
                           "With Cells Near the Robot'), and the same robot position without "
                           "the cells; states at t = -5 ms and t = 0.",
            "choices": {
                "vessel": f"d = {CELLS_D} um (paper)",
                "cells": f"shapes.cell_shape(): volume {V:.2f} um^3, area {A:.2f} um^2 "
                         f"(paper), largest radius {cell.max_radius():.2f} um (ours: 0.4 um "
                         "gap to each wall, the lubricating layer of a cell in a 6 um "
                         f"capillary), length {length:.2f} um; nose (convex front) "
                         "downstream, concave rear upstream; 256 nodes; rigid (paper)",
                "spacing": f"centre spacing {CELL_SPACING:.4f} um = V / (H pi (d/2)^2), the "
                           "3D tube hematocrit H = 25 % of cells of volume 90 um^3 in the "
                           "cylinder of diameter 6 um (paper: 25 % hematocrit)",
                "cell_motion": f"prescribed (vx, vy, omega) = ({CELL_SPEED:g}, 0, 0) (paper: "
                               "cells move at 1000 um/s); the Poiseuille flux (max speed u "
                               "of the undisturbed flow far away) is set so that the two "
                               "cells' total axial force is zero, by linearity: one solve "
                               "with cells moving in still fluid, one with fixed cells in "
                               "flow, combined exactly (cell_flux_solve); their lateral "
                               "force and torque (from the off-axis robot) are not zeroed",
                "robot": f"free circle r = 1 um at (x, y) = ({x_r}, {y_r}) um between the "
                         "cells (cell centres at -/+ spacing/2): y = 0.93 gives the paper's "
                         "+15 % speed error of the robot without cells (scan y = 0.90, 0.93, "
                         "0.96: +16.3, +15.1, +13.9 %); x: with cells the speed error is "
                         "+22, +27, +33, +36, +36.5, +27, -23 % at x = -1, 0, 0.7, 1.0, 1.2, "
                         "1.5, 1.9 um (static estimate with the true omega): largest near "
                         "x = 1.2, which is nearest the paper's +42 % (no x reaches it at "
                         "this height)",
                "no_cells": f"the same robot position, u = {CELLS_U_ALONE:g} um/s (every "
                            "relative error is independent of u by Stokes linearity)",
                "states": "t = -5 ms from backward quasi-static integration of the robot "
                          "and the cells (which move at 1000 um/s; the flux is re-solved "
                          "at every step), t = 0 the chosen configuration"},
            "geometry": {"d": CELLS_D, "cell_spacing": CELL_SPACING, "cell_speed": CELL_SPEED,
                         "hematocrit": HEMATOCRIT, "cell_volume": V, "cell_area": A,
                         "cell_max_radius": cell.max_radius(), "robot": list(CELLS_ROBOT),
                         "u_no_cells": CELLS_U_ALONE,
                         "cell_shape": {"kappa": float(cell.kappa), "lam": float(cell.lam),
                                        "rim": float(cell.rim), "tau": float(cell.tau)},
                         "cell_length": length}}
    return ScenarioPlan("cells", tasks, meta)
