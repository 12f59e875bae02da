"""The paper's reported numbers (DESIGN.md, "The paper's numbers to reproduce side by side";
paper tables "principal components", "relative position", "diameter").

Values are transcribed from the paper, never from our output; each carries its unit.
"""

from __future__ import annotations

PAPER = {
    "example_speed_um_s": 530.0,
    "example_omega_rad_s": -150.0,  # clockwise in the paper's figure (DESIGN.md sign note)
    "example_stress_min_pa": 0.8,
    "example_stress_max_pa": 3.9,
    "example_largest_mode": 2,
    "n_train": 800,
    "n_test": 200,
    "direction_error_bound_deg": 1.0,  # "mean error ... less than 1 degree"
    "pca_explained_2": 0.98,
    "logit": {"const": (-0.51, 0.09), "p1": (3.3, 0.3), "p2": (-4.6, 1.1)},
    "rp_rms": 0.032,
    "gamma": {
        "const": (1.66, 0.01), "p1": (0.68, 0.01), "p2": (4.05, 0.06),
        "p1^2": (2.74, 0.05), "p2^2": (11.0, 0.4), "p1*p2": (-5.4, 0.2),
    },
    "diameter_rms": 0.51,
    "diameter_rms_by_group": {"rp<0.2": 0.9, "rp>=0.2": 0.3},
    "group_counts": {"rp<0.2": 41, "0.2<=rp<0.5": 81, "rp>=0.5": 78},
    "distance_rms_by_group": {"rp<0.2": 0.5, "0.2<=rp<0.5": 0.2, "rp>=0.5": 0.05},
    "omega_min_correlation": 0.999,  # "above 99.9 % for all the samples"
    "omega_mean_abs_error": 0.51,
    "speed_ratio_a": (3.1, 0.2),
    "speed_ratio_b": (5.41, 0.03),
    "speed_ratio_median_rel_error": 0.08,
    "speed_mean_rel_error": 0.20,
    "speed_mean_rel_error_by_group": {"rp<0.2": 0.43, "0.2<=rp<0.5": 0.21, "rp>=0.5": 0.07},
    "snr_n": 210.0,
    "snr_n_db": 23.0,
    "damping_rate_per_s": 3.8e7,
    "damping_time_s": 30e-9,
    # Table "principal components": a_{h,k,s}, h = 1, 2; rows normal then tangential, k = 1..6
    "pca_weights": [
        [[-0.419, 0.508, -0.268, 0.060, 0.027, 0.010],
         [-0.419, 0.473, -0.298, 0.047, 0.018, 0.006]],
        [[0.451, 0.184, -0.266, -0.352, -0.181, -0.080],
         [0.451, 0.479, -0.097, -0.258, -0.132, -0.052]],
    ],
}

# Section "Generalizations" (tables "ellipse", "cells in vessel", "multiple"): signed relative
# errors (estimate / actual - 1) of the robot's speed and angular velocity; the angular
# velocity from the pattern shift over 5 ms leading to the pictured positions.
PAPER_GENERALIZATIONS = {
    # orientation of the ellipse (deg) -> (speed, angular velocity); "circle": same position
    "ellipse": {"ellipse 90 deg": (-0.32, -0.007), "ellipse 45 deg": (-0.44, -0.016),
                "ellipse 0 deg": (-0.65, -0.033), "circle": (-0.020, -0.030)},
    "cells": {"with cells": (0.42, 0.049), "no cells": (0.15, -0.013)},
    # robots numbered bottom to top; (speed, angular velocity) in the group and alone
    "group": {
        "group": {1: (-0.077, 0.036), 2: (-0.35, 0.055), 3: (1.30, -10.50), 4: (-0.065, 0.062)},
        "alone": {1: (-0.0004, -0.007), 2: (-0.24, -0.016), 3: (-0.40, -0.033),
                  4: (-0.020, -0.030)},
    },
    # robot 3 of the group: the stresses its estimates imply are "about 40 times larger than
    # the measured values" (measured / implied about 1/40)
    "group_robot3_measured_over_implied": 1.0 / 40.0,
    "curved_straight_until_ms": 30.0,  # estimates close to the truth
    "curved_bump_ms": (35.0, 55.0),  # estimates deviate
    "curved_bend_from_ms": 60.0,  # directions accurate, other estimates somewhat worse
    "curved_omega_lag_ms": 5.0,  # "tracks the change with a delay of about Delta t"
}
