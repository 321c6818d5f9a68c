"""`gwtool train` and `gwtool eval`: thin wrappers over gwtool.train.loop.train and gwtool.train.evaluate."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from gwtool.cli.options import SETUP_HELP, check_seed, check_setup
from gwtool.errors import GwtoolError
from gwtool.fileio import check_output_folder


def parse_wra(text: str | None) -> list[float] | None:
    """'0.4,0.2,0.4' -> [0.4, 0.2, 0.4] (forward, backward, rotate)."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise GwtoolError(f"--wra wants three comma-separated finite probabilities F,B,R, got {text!r}")
    return values


_RESUME_FIELDS = {"phantom": ("phantom",), "stage": ("stage",), "preset": ("preset",), "init": ("init",),
                  "reset_head": ("reset_head",), "reset_noise": ("reset_noise",), "demos": ("demos",),
                  "fill_method": ("fill", "method"), "fill_steps": ("fill", "steps"), "wra": ("fill", "wra"),
                  "seed": ("seed",)}


def check_resume_options(saved: dict, options: dict) -> None:
    """Options repeated with --resume must agree with the run's config.yaml (only --episodes may change)."""
    for name, value in options.items():
        if value is None or name not in _RESUME_FIELDS:
            continue
        current = saved
        for key in _RESUME_FIELDS[name]:
            current = current.get(key) if isinstance(current, dict) else None
        same = list(current) == list(value) if isinstance(value, list) else current == value
        if not same:
            flag = "--" + name.replace("_", "-").replace("fill-method", "fill")
            raise GwtoolError(f"{flag} {value} differs from the resumed run's config.yaml ({current}); "
                              "a resumed run keeps its configuration (only --episodes may change)")


def register(app: typer.Typer, phantom_app: typer.Typer | None = None, demo_app: typer.Typer | None = None,
             stats_app: typer.Typer | None = None) -> None:
    """Add `train` and `eval` to the top-level app."""

    @app.command("train")
    def train_cmd(
        phantom: Optional[str] = typer.Option(None, help="Phantom name or folder (default lad2d)."),
        stage: Optional[str] = typer.Option(None, help="proximal | medial | distal."),
        preset: Optional[str] = typer.Option(None, help="Experiment of Table 1: P1 P2 M1 M2 M3 D1 D2."),
        init: Optional[Path] = typer.Option(None, help="model.pt to initialise from (transfer learning)."),
        reset_head: Optional[bool] = typer.Option(None, "--reset-head", help="Re-initialise the final layer after --init."),
        reset_noise: Optional[bool] = typer.Option(None, "--reset-noise",
                                                   help="NoisyNet's noise scale back to its initial value after --init."),
        demos: Optional[Path] = typer.Option(None, help="Folder of demonstration episodes (DQfD)."),
        fill: Optional[str] = typer.Option(None, help="Initial replay fill: wra | policy | mixed."),
        fill_steps: Optional[int] = typer.Option(None, help="Transitions in the initial fill (Table 1: 10000/20000)."),
        wra: Optional[str] = typer.Option(None, help="WRA probabilities F,B,R, e.g. 0.4,0.2,0.4."),
        episodes: Optional[int] = typer.Option(None, help="Training episodes (default 1000)."),
        seed: Optional[int] = typer.Option(None, help="Random seed (default 0)."),
        out: Optional[Path] = typer.Option(None, help="Run folder (default runs/<model>-seed<seed>)."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last checkpoint."),
        config: Optional[Path] = typer.Option(None, help="Run config YAML (preset < YAML < options)."),
        progress: bool = typer.Option(True, help="Show a progress bar."),
    ) -> None:
        """Train a Rainbow + DQfD agent on one stage (segment-wise learning, Table 1)."""
        from gwtool.train.config import read_yaml
        from gwtool.train.loop import train
        from gwtool.train.presets import compose_config

        check_seed(seed)
        options = dict(phantom=phantom, stage=stage, init=str(init) if init else None, reset_head=reset_head,
                       reset_noise=reset_noise,
                       demos=str(demos) if demos else None, fill_method=fill, fill_steps=fill_steps,
                       wra=parse_wra(wra), episodes=episodes, seed=seed)
        if resume:
            if out is None:
                raise GwtoolError("--resume needs --out RUN (the run folder to continue)")
            if config is not None:
                raise GwtoolError("--config does not apply to --resume: the run keeps its own config.yaml")
            from gwtool.runs import RunFolder
            from gwtool.train.loop import resume_config

            check_resume_options(resume_config(RunFolder(out)).to_dict(), {**options, "preset": preset})
            result = train(None, out, resume=True, episodes=episodes, progress=progress)
        else:
            yaml_data = read_yaml(config) if config else None
            cfg = compose_config(preset, yaml_data, config, **options)
            out = out or Path("runs") / f"{cfg.model}-seed{cfg.seed}"
            result = train(cfg, out, progress=progress)
        typer.echo(result.summary())
        if result.interrupted:
            raise typer.Exit(130)  # saved; a chained script (P2 then M3) should not go on

    @app.command("eval")
    def eval_cmd(
        model: Path = typer.Argument(..., help="model.pt of a training run."),
        phantom: str = typer.Option("lad2d", help="Phantom name or folder."),
        stage: str = typer.Option(..., help="proximal | medial | distal."),
        episodes: int = typer.Option(100, help="Evaluation episodes."),
        seed: int = typer.Option(0, help="Random seed."),
        max_steps: int = typer.Option(500, help="Step limit per episode (paper: 500)."),
        setup: Optional[str] = typer.Option(None, help=SETUP_HELP + " Default: the set-up the model's run trained with."),
        out: Optional[Path] = typer.Option(None, help="Output folder (default: eval-<stage> beside the model)."),
        progress: bool = typer.Option(True, help="Show a progress bar."),
    ) -> None:
        """Greedy evaluation with the mean weights: writes episodes.csv and summary.json, prints a summary."""
        from gwtool.train.config import TaskConfig, validate_config
        from gwtool.train.evaluate import evaluate, run_setup

        check_seed(seed)
        check_setup(setup)
        if setup is None:
            setup = run_setup(model)
        if episodes < 1:
            raise GwtoolError(f"--episodes must be at least 1, got {episodes}")
        task = validate_config({"phantom": phantom, "stage": stage, "seed": seed, "max_steps": max_steps,
                                "env": {"setup": setup}}, kind=TaskConfig)
        out = out or model.parent / f"eval-{stage}"
        check_output_folder(out)
        summary = evaluate(model, out, task, episodes=episodes, progress=progress)
        typer.echo(summary.text())
