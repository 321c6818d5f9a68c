"""`gwtool calibrate`: fit the simulator's set-up to a robot's command-to-motion statistics (issue 13).

Modules, one concept each: targets (what is matched: a robot log or a motion-statistics file), script
(the fixed command script), parameters (the calibration file: free set-up fields and bounds), loss
(count-weighted total-variation distance), evaluate (one candidate through the simulator), search
(Optuna CMA-ES on a SQLite study, several worker processes), report (tables, JSON and a figure).
Format and usage: docs/calibration.md.
"""
