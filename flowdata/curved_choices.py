"""The curved-vessel scenario's descriptive texts (sidecar ``description`` and ``choices``).

Kept apart from ``flowdata.curved`` so that editing a sentence does not change the cache key
of its solves (``curved.cache_key`` hashes the computing sources only).
"""

__all__ = ["DESCRIPTION", "CHOICES"]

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
