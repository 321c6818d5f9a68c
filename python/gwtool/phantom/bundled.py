"""Where the bundled phantoms live: `phantoms/` in the source tree, `gwtool/phantoms_data/` in a wheel."""

from __future__ import annotations

from pathlib import Path


def bundled_root() -> Path:
    """The folder holding the bundled phantom folders (wheel data first, then the source tree)."""
    pkg = Path(__file__).resolve().parent.parent
    wheel = pkg / "phantoms_data"
    if wheel.is_dir():
        return wheel
    return pkg.parent.parent / "phantoms"


def list_bundled() -> list[str]:
    """Names of the bundled phantoms (folders with a phantom.yaml)."""
    root = bundled_root()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "phantom.yaml").is_file())


def resolve(name_or_path: str | Path) -> Path:
    """A bundled name or a folder path -> the phantom folder."""
    p = Path(name_or_path)
    if (p / "phantom.yaml").is_file():
        return p
    if isinstance(name_or_path, str) and "/" not in name_or_path and name_or_path not in (".", ".."):
        cand = bundled_root() / name_or_path
        if (cand / "phantom.yaml").is_file():
            return cand
    return p
