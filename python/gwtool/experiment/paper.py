"""The paper's published numbers (Kweon et al., Table 2 and the text) and the comparisons it makes.

Steps and operating time are mean +- sd over the three runs' episodes in each window; the success
milestones are the episodes at which the 100-episode success rate first exceeded 95 % / 99 %
(None: never). Operating time is seconds on the real robot.
"""

from __future__ import annotations

# model: (ep95, ep99, steps first100, last100, last500, time first100, last100, last500) as (mean, sd)
TABLE2: dict[str, dict[str, object]] = {
    "P1": {"ep95": 201, "ep99": 401, "steps_first100": (145.3, 92.2), "steps_last100": (73.7, 30.7),
           "steps_last500": (80.1, 41.3), "time_first100": (16.00, 9.48), "time_last100": (9.59, 5.96),
           "time_last500": (10.40, 6.32)},
    "P2": {"ep95": 188, "ep99": 216, "steps_first100": (164.8, 99.9), "steps_last100": (63.1, 19.4),
           "steps_last500": (67.7, 28.3), "time_first100": (17.43, 9.70), "time_last100": (8.99, 5.88),
           "time_last500": (9.29, 6.00)},
    "M1": {"ep95": 560, "ep99": None, "steps_first100": (179.3, 85.5), "steps_last100": (203.2, 77.7),
           "steps_last500": (203.8, 77.0), "time_first100": (18.94, 9.19), "time_last100": (20.43, 9.08),
           "time_last500": (20.78, 9.26)},
    "M2": {"ep95": 195, "ep99": 325, "steps_first100": (291.5, 142.3), "steps_last100": (162.2, 33.3),
           "steps_last500": (165.3, 40.2), "time_first100": (26.83, 12.42), "time_last100": (17.48, 7.03),
           "time_last500": (17.63, 7.40)},
    "M3": {"ep95": 212, "ep99": 446, "steps_first100": (435.9, 116.3), "steps_last100": (157.6, 37.2),
           "steps_last500": (160.7, 41.3), "time_first100": (39.41, 11.64), "time_last100": (17.24, 6.66),
           "time_last500": (17.56, 7.17)},
    "D1": {"ep95": None, "ep99": None, "steps_first100": (346.6, 154.5), "steps_last100": (375.6, 180.8),
           "steps_last500": (353.9, 186.4), "time_first100": (30.16, 12.57), "time_last100": (33.63, 16.00),
           "time_last500": (32.46, 16.72)},
    "D2": {"ep95": 646, "ep99": None, "steps_first100": (218.7, 134.2), "steps_last100": (183.6, 90.7),
           "steps_last500": (184.8, 98.6), "time_first100": (21.69, 12.97), "time_last100": (21.65, 11.44),
           "time_last500": (21.21, 11.47)},
}

# Findings stated in the text (Results), checked against the runs where they apply.
FINDINGS = {
    "D1": "success rate 25 % over the last 100 episodes (regressed without weight initialisation)",
    "D2": "success rate 98.0 % over the last 300 episodes",
    "P1_vs_P2": "P2 needs fewer steps over the last 500 episodes (80.1 +- 41.3 vs 67.7 +- 28.3, p < 0.0001) and less "
                "operating time (10.40 +- 6.32 s vs 9.29 +- 6.00 s, p < 0.0001)",
}
PAPER_LAST100_SUCCESS = {"D1": 0.25}
PAPER_LAST300_SUCCESS = {"D2": 0.98}

# The paper's comparisons (paired Wilcoxon, p < 0.001): stage, model A, model B.
COMPARISONS: tuple[tuple[str, str, str], ...] = (
    ("proximal", "P1", "P2"),
    ("medial", "M1", "M2"),
    ("medial", "M1", "M3"),
    ("medial", "M2", "M3"),
    ("distal", "D1", "D2"),
)
STAGE_MODELS = {"proximal": ("P1", "P2"), "medial": ("M1", "M2", "M3"), "distal": ("D1", "D2")}
