"""Experiments: Table 1's graph of training runs as one command (local pool or Ray), Table 2 beside the paper."""

from gwtool.experiment.graph import Plan, Task, build_plan, task_state
from gwtool.experiment.spec import ExperimentSpec, NodeSpec, bundled_specs, load_spec

__all__ = ["ExperimentSpec", "NodeSpec", "Plan", "Task", "build_plan", "bundled_specs", "load_spec", "task_state",
           "run_experiment", "write_report"]


def __getattr__(name: str):
    # the runner and the report import executors, stats and plotting: load them on first use
    if name == "run_experiment":
        from gwtool.experiment.runner import run_experiment

        return run_experiment
    if name == "write_report":
        from gwtool.experiment.report import write_report

        return write_report
    raise AttributeError(name)
