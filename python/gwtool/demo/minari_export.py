"""Export a demonstration folder as a Minari offline-RL dataset (the brief's standard dataset format).

Each demo episode becomes one Minari episode: observations are the environment's frame stacks
(frames[max(0, t-3)..t], first frame repeated, newest last) for t = 0..T, actions Discrete(3),
rewards, and the last step terminated / truncated from the episode's flags; infos carry tip_px.
An episode that ended without either flag (an operator abort) is stored truncated at its last
step, since it stopped without reaching a terminal state.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np
from gymnasium import spaces
from tqdm import tqdm

from gwtool import __version__
from gwtool.demo.format import DemoEpisode, episode_paths, load_episode
from gwtool.errors import GwtoolError

FRAME_STACK = 4  # EnvConfig.frame_stack: the paper's four stacked 84x84 frames
N_ACTIONS = 3  # 0 forward, 1 backward, 2 rotate


def require_minari() -> None:
    """Import minari and its HDF5 backend, or say in one line how to install them."""
    try:
        import h5py  # noqa: F401  (minari's default storage format)
        import minari  # noqa: F401
    except ModuleNotFoundError as exc:
        raise GwtoolError(f"{exc.name} is not installed; install the export extra: pip install 'gwtool[minari]'") from None


def stack_frames(frames: np.ndarray, k: int = FRAME_STACK) -> np.ndarray:
    """(T+1, H, W) frames -> (T+1, k, H, W) observations, frame t newest, the first frame repeated at the start."""
    n = len(frames)
    idx = np.clip(np.arange(n)[:, None] + np.arange(-k + 1, 1)[None, :], 0, None)
    return frames[idx]


def default_root() -> Path:
    """Minari's dataset root: $MINARI_DATASETS_PATH, else ~/.minari/datasets."""
    env = os.environ.get("MINARI_DATASETS_PATH")
    return Path(env) if env else Path.home() / ".minari" / "datasets"


@contextlib.contextmanager
def datasets_root(root: str | os.PathLike) -> Iterator[Path]:
    """Point minari at `root` for the duration (minari reads only MINARI_DATASETS_PATH)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield Path(root)
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _load(directory: Path, include_aborted: bool, progress: bool) -> list[tuple[Path, DemoEpisode]]:
    paths = episode_paths(directory, include_aborted)
    if not paths:
        hint = "" if include_aborted else " (aborted episodes are left out unless --include-aborted)"
        raise GwtoolError(f"no demonstration episodes (episode_*.npz) to export{hint}", directory)

    # leave=False: a bad file's one-line error is not glued to the end of a half-drawn bar
    with tqdm(paths, desc="reading demonstrations", unit="ep", disable=not progress, leave=False) as bar:
        loaded = [(p, load_episode(p)) for p in bar]
    first_path, first = loaded[0]
    for path, ep in loaded:
        if ep.steps == 0:
            raise GwtoolError("episode has no steps; a Minari episode needs at least one", path)
        if ep.frames.shape[1:] != first.frames.shape[1:]:
            raise GwtoolError(f"frame size {ep.frames.shape[1:]} differs from {first.frames.shape[1:]} "
                              f"of {first_path.name}", path)
        if (ep.phantom, ep.phantom_hash) != (first.phantom, first.phantom_hash):
            raise GwtoolError(f"phantom {ep.phantom!r} ({ep.phantom_hash}) differs from {first.phantom!r} "
                              f"({first.phantom_hash}) of {first_path.name}; export one phantom per dataset", path)
    return loaded


def _buffer(index: int, ep: DemoEpisode):
    """One demo episode as a minari EpisodeBuffer (T+1 observations and infos, T steps)."""
    from minari.data_collector import EpisodeBuffer

    t = ep.steps
    terminations = np.zeros(t, dtype=bool)
    truncations = np.zeros(t, dtype=bool)
    terminations[-1] = ep.terminated
    truncations[-1] = ep.truncated or not ep.terminated
    return EpisodeBuffer(
        id=index,
        seed=None if ep.seed is None else int(ep.seed),
        options={"target": ep.target},  # the env's reset(options={"target": ...}) that replays it
        observations=stack_frames(ep.frames),
        actions=ep.actions.astype(np.int64),
        rewards=ep.rewards.astype(np.float64),
        terminations=terminations,
        truncations=truncations,
        infos={"tip_px": ep.tip_px.astype(np.float32)},
    )


def _spaces(frame_shape: tuple[int, ...]):
    obs = spaces.Box(0, 255, (FRAME_STACK, *frame_shape), np.uint8)
    return obs, spaces.Discrete(N_ACTIONS)


def _write(dataset_id: str, loaded: list[tuple[Path, DemoEpisode]], directory: Path) -> None:
    """Create the dataset under the current MINARI_DATASETS_PATH."""
    import minari

    eps = [ep for _, ep in loaded]
    obs_space, act_space = _spaces(eps[0].frames.shape[1:])
    sources = sorted({ep.source for ep in eps})
    kwargs = {}
    if "jpeg_encoding" in inspect.signature(minari.create_dataset_from_buffers).parameters:
        kwargs["jpeg_encoding"] = False  # keep frames lossless
    with warnings.catch_warnings():
        # minari advises on optional metadata (permalink, e-mail, env spec) that a demo folder does not have
        warnings.filterwarnings("ignore", category=UserWarning, module=r"minari\.utils")
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            [_buffer(i, ep) for i, ep in enumerate(eps)],
            observation_space=obs_space,
            action_space=act_space,
            algorithm_name="gwtool demo " + "+".join(sources),
            author="gwtool",
            description=f"gwtool guidewire-navigation demonstrations from {directory} ({len(eps)} episodes)",
            data_format="hdf5",
            **kwargs,
        )
    dataset.storage.update_metadata({
        "phantom": eps[0].phantom,
        "phantom_hash": eps[0].phantom_hash,
        "targets": sorted({ep.target for ep in eps}),
        "source": "+".join(sources),
        "frame_stack": FRAME_STACK,
        "gwtool_version": __version__,
    })
    dataset.storage.update_episode_metadata([
        {"demo_file": p.relative_to(directory).as_posix(), "target": ep.target, "source": ep.source,
         "success": bool(ep.success), "aborted": bool(ep.aborted), "terminal_reason": ep.terminal_reason,
         "operator": ep.operator}
        for p, ep in loaded
    ])


def export_minari(
    directory: str | os.PathLike,
    dataset_id: str,
    root: str | os.PathLike | None = None,
    include_aborted: bool = False,
    force: bool = False,
    progress: bool = False,
) -> Path:
    """Write the demonstration folder as Minari dataset `dataset_id` under `root`; returns the dataset folder.

    The dataset is built in a temporary folder inside `root` and moved into place at the end, so a
    failure leaves nothing half-written and `force` replaces an existing dataset only on success.
    """
    require_minari()
    from minari.dataset.minari_dataset import parse_dataset_id

    directory = Path(directory)
    try:
        namespace, _, _ = parse_dataset_id(dataset_id)
    except ValueError:
        raise GwtoolError(f"malformed Minari dataset id {dataset_id!r} (expected [namespace/]name-vN, "
                          "e.g. gwtool/lad2d-expert-v0)") from None
    # absolute: minari joins MINARI_DATASETS_PATH onto paths it already derived from it
    root = (Path(root) if root is not None else default_root()).absolute()
    if root.exists() and not root.is_dir():
        raise GwtoolError("Minari datasets root exists and is not a folder", root)
    final = root / dataset_id
    if final.exists() and not force:
        raise GwtoolError(f"Minari dataset {dataset_id} already exists (use --force to replace it)", final)
    loaded = _load(directory, include_aborted, progress)

    try:
        root.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".gwtool-export-", dir=root))
    except OSError as exc:
        raise GwtoolError(f"cannot create the Minari datasets root ({exc.strerror})", root) from None
    try:
        with datasets_root(staging):
            _write(dataset_id, loaded, directory)
        with datasets_root(root):
            if namespace is not None:
                _ensure_namespace(namespace)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            os.replace(final, staging / ".replaced")  # removed with the staging folder
        os.replace(staging / dataset_id, final)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return final


def _ensure_namespace(namespace: str) -> None:
    from minari.namespace import create_namespace, list_local_namespaces

    if namespace not in list_local_namespaces():
        create_namespace(namespace, description="gwtool demonstrations")
