"""Evaluation statistics and figures over run folders (paper Table 2, Figures 4-6, Wilcoxon tests)."""

from gwtool.stats.compare import WilcoxonResult, compare_runs, paired_wilcoxon, rank_biserial
from gwtool.stats.motion import MotionStats, motion_stats, visible_displacements
from gwtool.runs import EpisodeTable, Run, load_episodes, load_run, load_runs
from gwtool.stats.groups import group_runs
from gwtool.stats.success import first_reaching, moving_success_rate
from gwtool.stats.summary import summarise, to_csv, to_markdown

__all__ = [
    "EpisodeTable", "MotionStats", "Run", "WilcoxonResult", "compare_runs", "first_reaching",
    "group_runs", "load_episodes", "load_run", "load_runs", "motion_stats", "moving_success_rate",
    "paired_wilcoxon", "rank_biserial", "summarise", "to_csv", "to_markdown", "visible_displacements",
]
