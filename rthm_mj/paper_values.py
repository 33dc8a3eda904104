"""Published numbers of the paper (Fu, Shi, Ren et al.), for side-by-side comparison. Percent.

Tables 6 and 7: J1, J2, J3 of RotThrust and tower-top displacement, test vs OpenFAST, per load case, without
("none") and with the adaptive compensator. Printed as published, including the sign oddities of LC1 J2
(Test-Adaptive: +4.67) and LC4 J1 (Test-Adaptive: -2.35), which are most likely typesetting slips.
"""

PAPER_TABLES_6_7 = {
    # (lc, object, strategy): (J1, J2, J3)
    (1, "rot_thrust", "none"): (4.68, -11.25, 5.43),
    (1, "rot_thrust", "adaptive"): (1.22, 4.67, 4.49),
    (2, "rot_thrust", "none"): (5.35, -9.54, 4.39),
    (2, "rot_thrust", "adaptive"): (2.12, -1.98, 3.65),
    (3, "rot_thrust", "none"): (5.45, -9.69, 3.81),
    (3, "rot_thrust", "adaptive"): (1.80, -2.75, 3.29),
    (4, "rot_thrust", "none"): (5.61, -10.75, 4.67),
    (4, "rot_thrust", "adaptive"): (-2.35, -2.73, 3.47),
    (5, "rot_thrust", "none"): (5.42, -9.79, 4.66),
    (5, "rot_thrust", "adaptive"): (1.68, -2.18, 3.25),
    (1, "tower_top_displacement", "none"): (12.88, -16.30, 7.24),
    (1, "tower_top_displacement", "adaptive"): (5.40, -6.72, 6.59),
    (2, "tower_top_displacement", "none"): (12.51, -14.31, 6.48),
    (2, "tower_top_displacement", "adaptive"): (5.48, -6.36, 5.64),
    (3, "tower_top_displacement", "none"): (8.59, -9.79, 5.68),
    (3, "tower_top_displacement", "adaptive"): (3.63, -4.78, 4.92),
    (4, "tower_top_displacement", "none"): (13.08, -15.10, 7.89),
    (4, "tower_top_displacement", "adaptive"): (5.42, -7.29, 6.76),
    (5, "tower_top_displacement", "none"): (12.43, -15.01, 6.80),
    (5, "tower_top_displacement", "adaptive"): (4.89, -5.74, 4.79),
}

#: Section 3 / Figs. 3-5: maximum correlation error |Ec - 1| (percent) of the numerical study.
PAPER_STUDY_MAX_EC_PERCENT = {
    1: {"all": 0.2},
    2: {"all": 0.5},
    3: {"adaptive": 0.5, "poly2": 3.0, "poly3": 4.0},
}

#: Section 3 / Fig. 2: loop delay identified with a 0.4 N, 2 Hz sine (model scale).
PAPER_LOOP_DELAY_S = 0.022
