"""The search: Optuna's CMA-ES sampler on a SQLite study that several worker processes share.

`OUT/study.db` is an ordinary Optuna study (`optuna.load_study(study_name="calibrate",
storage="sqlite:///OUT/study.db")` or `optuna-dashboard` inspect it): trial 0 is the starting values,
each trial's user attributes hold its TV distance, steps error, simulator failures, wall time and the
simulated counts (so the report needs no re-run). Workers are spawned processes, each with its own
sampler (seed + worker index) on the one study; a trial counts towards `trials` only when it completed
(a candidate the set-up model refuses is pruned, with the reason in its `invalid` attribute). Ctrl-C
stops every worker after its running command: finished trials stay in the database, the running one is
marked failed, and `resume=True` continues the study to the same number of completed trials; a killed
worker's trial is failed by Optuna's heartbeat when the study resumes. With one worker the search is
deterministic given the seed; with several, the order in which trials finish varies.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue
import signal
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import optuna
from optuna.study import MaxTrialsCallback
from optuna.trial import TrialState
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from gwtool.calibrate.job import Job, Prepared, prepare
from gwtool.calibrate.parameters import InvalidCandidate
from gwtool.calibrate.report import stats_to_json
from gwtool.errors import GwtoolError
from gwtool.fileio import remove_stale_temps

STUDY = "calibrate"
HEARTBEAT_S = 10
START_WAIT_S = 300.0  # how long workers 1.. wait for worker 0 to take the queued start trial
MAX_TRIALS_FACTOR = 5  # at most this many trials of any state per completed one asked for (all refused: stop)


class Interrupted(Exception):
    """Ctrl-C: the search stopped with `completed` trials kept."""

    def __init__(self, completed: int) -> None:
        super().__init__(f"interrupted with {completed} completed trial(s) kept")
        self.completed = completed


def storage(path: Path) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeat_interval
        return optuna.storages.RDBStorage(
            f"sqlite:///{path}", heartbeat_interval=HEARTBEAT_S, grace_period=3 * HEARTBEAT_S,
            engine_kwargs={"connect_args": {"timeout": 60}})


def open_study(job: Job, prepared: Prepared, db: Path, resume: bool) -> Any:
    """Create the study (trial 0 = the starting values) or, with resume, reopen it after checking its inputs."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if db.exists() and not resume:
        raise GwtoolError("a calibration study is already here; --resume continues it, or choose another --out", db)
    if resume and not db.exists():
        raise GwtoolError("--resume: no calibration study here to continue", db)
    if resume:
        try:
            study = optuna.load_study(study_name=STUDY, storage=storage(db))
        except Exception as exc:  # noqa: BLE001 - a foreign or damaged database
            raise GwtoolError(f"--resume: not a gwtool calibration study ({type(exc).__name__})", db) from None
        if study.user_attrs.get("fingerprint") != job.fingerprint():
            raise GwtoolError("--resume: the study was made from another calibration file, target or model", db)
        return study
    # The study is built in a temp file and renamed into place, so `study.db` appears whole: a reader
    # (optuna-dashboard, a script polling it) that opens it while SQLite's schema is being created would
    # otherwise race Optuna's CREATE TABLE ("table studies already exists") and stop the search.
    db.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(db)
    fd, tmp = tempfile.mkstemp(prefix=f".{db.name}.", suffix=".tmp", dir=db.parent)
    os.close(fd)
    try:
        store = storage(Path(tmp))
        study = optuna.create_study(study_name=STUDY, storage=store, direction="minimize")
        study.set_user_attr("fingerprint", job.fingerprint())
        study.set_user_attr("parameters", [p.path for p in prepared.calibration.parameters])
        study.enqueue_trial(prepared.calibration.start, user_attrs={"role": "start"})
        store.remove_session()
        store.engine.dispose()
        os.replace(tmp, db)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return optuna.load_study(study_name=STUDY, storage=storage(db))


def completed(study: Any) -> list[Any]:
    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def optimise(job: Job, prepared: Prepared, db: Path, trials: int, workers: int = 1, resume: bool = False,
             progress: bool = True) -> Any:
    """Run the study until `trials` trials completed, on `workers` spawned processes; returns the study."""
    study = open_study(job, prepared, db, resume)
    if len(completed(study)) >= trials:
        return study
    ctx = multiprocessing.get_context("spawn")
    errors: Any = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(job, str(db), trials, i, errors), daemon=True) for i in range(workers)]
    for p in procs:
        p.start()
    try:
        _watch(db, procs, trials, errors, progress)
    except KeyboardInterrupt:
        # A terminal's Ctrl-C reaches every worker (one process group); a signal sent to this process
        # alone is passed on. Each worker stops after its running command, its trial marked failed.
        # A second Ctrl-C during this bounded shutdown is ignored rather than cutting it short.
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            for p in procs:
                p.join(timeout=2)
                if p.is_alive():
                    os.kill(p.pid, signal.SIGINT)
            for p in procs:
                p.join(timeout=60)
        finally:
            signal.signal(signal.SIGINT, previous)
        raise Interrupted(len(completed(study))) from None
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
    return study


def _watch(db: Path, procs: list, trials: int, errors: Any, progress: bool) -> None:
    columns = [TextColumn("calibrate"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("{task.fields[best]}")]
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task("trials", total=trials, best="")
        store = storage(db)
        sid = store.get_study_id_from_name(STUDY)  # counts and the best value only: no trial is loaded
        while True:
            n = store.get_n_trials(sid, state=TrialState.COMPLETE)
            best = store.get_best_trial(sid).value if n else None
            bar.update(task, completed=min(n, trials), best=f"best loss {best:.4f}" if best is not None else "")
            try:
                message = errors.get_nowait()
            except queue.Empty:
                message = None
            if message is not None:
                raise GwtoolError(message)
            if not any(p.is_alive() for p in procs):
                break
            time.sleep(1.0)
    try:
        message = errors.get(timeout=0.5)
    except queue.Empty:
        message = None
    for i, p in enumerate(procs):
        p.join()
        if message is None and p.exitcode != 0:
            message = f"calibration worker {i} stopped with exit code {p.exitcode}"
    if message is not None:
        raise GwtoolError(message)


def _worker(job: Job, db: str, trials: int, index: int, errors: Any) -> None:
    """One worker process: rebuild the job, share the study, stop at `trials` completed trials."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    interrupted = []

    def on_sigint(signum: int, frame: Any) -> None:
        # Only the first Ctrl-C interrupts: the parent passes SIGINT on to a worker still alive after 2 s,
        # and a second KeyboardInterrupt inside Optuna's clean-up of the stopped trial (slow under load)
        # or after this function returned would print a traceback from multiprocessing's bootstrap.
        interrupted.append(signum)
        if len(interrupted) == 1:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    try:
        # ERROR: Ctrl-C fails the running trial, and Optuna's warning about it would print a traceback to the user
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        prepared = prepare(job)
        spec = prepared.calibration.spec.search
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # x0 / sigma0 are deprecated for Optuna 6 (pinned below it)
            sampler = optuna.samplers.CmaEsSampler(x0=prepared.calibration.start, sigma0=spec.sigma0,
                                                   seed=spec.seed + index, popsize=spec.popsize)
        study = optuna.load_study(study_name=STUDY, storage=storage(Path(db)), sampler=sampler)
        if index > 0:
            # On SQLite two workers can pop the same enqueued trial (optuna#4002, #4621): the second one's
            # tell then fails with "Cannot tell a COMPLETE trial". Worker 0 takes the queued start trial.
            deadline = time.monotonic() + START_WAIT_S
            while study.get_trials(deepcopy=False, states=(TrialState.WAITING,)) and time.monotonic() < deadline:
                time.sleep(0.2)
        stop = [MaxTrialsCallback(trials, states=(TrialState.COMPLETE,)),
                MaxTrialsCallback(MAX_TRIALS_FACTOR * trials + 10, states=None)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            study.optimize(lambda trial: objective(trial, prepared), callbacks=stop, gc_after_trial=False)
    except KeyboardInterrupt:
        return
    except GwtoolError as exc:
        errors.put(str(exc))
    except Exception as exc:  # noqa: BLE001 - reported by the parent on one line
        # A Ctrl-C that lands while Optuna records a finished trial makes its clean-up fail ("Cannot tell
        # a COMPLETE trial"): the trial is stored, the worker was stopped, and that is not an error.
        if not interrupted:
            errors.put(f"calibration worker {index} failed: {type(exc).__name__}: {exc}")


def objective(trial: Any, prepared: Prepared) -> float:
    """Suggest the free parameters, simulate the script, store the counts; prune a refused candidate."""
    values = {p.path: trial.suggest_float(p.path, p.low, p.high, log=p.log)
              for p in prepared.calibration.parameters}
    try:
        ev = prepared.evaluator.simulate(prepared.calibration.candidate(values))
    except InvalidCandidate as exc:
        trial.set_user_attr("invalid", str(exc)[:500])
        raise optuna.TrialPruned() from None
    for key in ("tv", "steps_error", "sim_errors", "commands", "wall_s"):
        trial.set_user_attr(key, getattr(ev, key))
    trial.set_user_attr("stats", stats_to_json(ev.stats, ev.steps))
    return ev.loss
