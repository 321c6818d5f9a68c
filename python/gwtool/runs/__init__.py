"""Run folders, the format `gwtool train` and `gwtool eval` write and `gwtool stats` reads (docs/contracts.md).

`RUN/config.yaml` (the run's config), `RUN/episodes.csv` (a row per episode), `RUN/trajectories/
episode_NNNNN.npz` (tip paths), `RUN/tb/` (TensorBoard), `RUN/checkpoints/last.pt` (resumable
state), `RUN/model.pt` (the agent). This package owns the paths and the files' layouts; what the
config and checkpoint hold is the training package's (gwtool.train).
"""

from gwtool.runs.episodes import EPISODE_COLUMNS, EpisodeLog, EpisodeTable, episodes_csv_text, load_episodes
from gwtool.runs.folder import RunFolder
from gwtool.runs.run import Run, load_run, load_runs, run_phantom
from gwtool.runs.trajectories import Trajectory, list_trajectories, load_trajectory, write_trajectory

__all__ = [
    "EPISODE_COLUMNS", "EpisodeLog", "EpisodeTable", "Run", "RunFolder", "Trajectory", "episodes_csv_text",
    "list_trajectories", "load_episodes", "load_run", "load_runs", "load_trajectory", "run_phantom", "write_trajectory",
]
