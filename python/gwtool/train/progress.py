"""Rich progress bars of a run (phases pretrain / fill / train / eval): episode, success rate, steps, updates/s."""

from __future__ import annotations

from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn


class RunProgress:
    """A rich progress bar with episode, success rate, steps and updates/s; silent when disabled."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self._progress = None

    def __enter__(self) -> "RunProgress":
        if self.enabled:
            self._progress = Progress(
                TextColumn("{task.description:>8}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("success {task.fields[success]}  steps {task.fields[steps]}  updates/s {task.fields[ups]}"),
                TimeElapsedColumn(),
            )
            self._progress.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)

    def add(self, name: str, total: int, completed: int) -> Any:
        if self._progress is None:
            return None
        return self._progress.add_task(name, total=total, completed=completed, success="-", steps="-", ups="-")

    def advance(self, task: Any, n: int, **fields: Any) -> None:
        if self._progress is not None and task is not None:
            self._progress.update(task, advance=n, **fields)
