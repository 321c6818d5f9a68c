"""phantom.yaml, format version 1: the documented, validated source of truth of a phantom folder.

Editable by a user (then `gwtool phantom build DIR` recomputes what depends on them):
  name, description, mm_per_px, depth_mm, entry_px, catheter.inner_diameter_mm,
  catheter.length_mm, params.*, zones (path-length intervals along the main vessel, px),
  targets.<name>.position_px (rename a target by renaming its key), stages.
Derived (rewritten by build; delete zones/stages to re-derive them from params):
  entry_direction, catheter.path_px, targets.<name>.{zone, vessel, path_length_px, path_px,
  subgoals_px, terminals_px}, graph.
All positions are image pixels (x = column, y = row); lengths in px unless the key says mm.
Files people exchange must not make gwtool write outside the folder or allocate without bound: file
names are plain names inside the folder, every number is finite and every size bounded (below).
"""

from __future__ import annotations

from pathlib import PurePosixPath, PureWindowsPath
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

FORMAT = "gwtool-phantom"
VERSION = 1

Point = tuple[float, float]
Point3 = tuple[float, float, float]

# Bounds on what a phantom.yaml may ask for (each also bounds an allocation: catheter points ~
# length_mm / mm_per_px / 20, subgoals ~ path length / spacing).
MM_PER_PX_MIN, MM_PER_PX_MAX = 1e-3, 10.0
DEPTH_MM_MAX = 50.0
CATHETER_LENGTH_MM_MAX = 2000.0
WINDOW_HALF_PX = 42.0  # half the 84 px focus window: a reach radius beyond it covers the whole window
MAX_TARGETS = 256


def file_in_folder(name: str) -> str:
    """A plain file name: phantom files are read and written inside the phantom's own folder."""
    if (not name or name in (".", "..") or "\0" in name or PurePosixPath(name).name != name
            or PureWindowsPath(name).name != name):
        raise ValueError(f"must be a file name inside the phantom folder (no folders, '..' or absolute paths), "
                         f"not {name!r}")
    return name


FileName = Annotated[str, AfterValidator(file_in_folder)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class GraphParamsDoc(_Strict):
    spur_factor: float = Field(1.6, gt=0, le=20,
                               description="prune end branches shorter than this x junction radius + extra")
    spur_extra_px: float = Field(3.0, ge=0, le=1000)
    merge_factor: float = Field(0.8, ge=0, le=20, description="merge junctions closer than this x radius")
    smooth_sigma_px: float = Field(2.0, ge=0, le=100, description="centreline smoothing along the skeleton")


class ParamsDoc(_Strict):
    subgoal_spacing_px: float = Field(20.0, ge=1, le=10_000,
                                      description="subgoal spacing after bifurcations (paper: 20 px)")
    goal_radius_px: float = Field(6.0, gt=0, le=WINDOW_HALF_PX, description="tip within this distance reaches the goal")
    subgoal_radius_px: float = Field(6.0, gt=0, le=WINDOW_HALF_PX)
    terminal_radius_px: float = Field(5.0, gt=0, le=WINDOW_HALF_PX)
    zone_fractions: tuple[float, float] = Field((0.3, 0.7), description="default zone split of the main vessel")
    graph: GraphParamsDoc = GraphParamsDoc()

    @field_validator("zone_fractions")
    @classmethod
    def _ordered(cls, v):
        if not 0.0 < v[0] < v[1] < 1.0:
            raise ValueError("zone_fractions must satisfy 0 < a < b < 1")
        return v


class CatheterDoc(_Strict):
    inner_diameter_mm: float = Field(1.8, gt=0, le=10, description="guiding catheter lumen (JL 3.5 6 Fr: 1.8 mm)")
    length_mm: float = Field(300.0, gt=0, le=CATHETER_LENGTH_MM_MAX,
                             description="straight catheter laid back from the ostium")
    path_px: list[Point] | None = Field(None, description="derived: catheter centreline, last point = entry")


class TargetDoc(_Strict):
    position_px: Point
    zone: str | None = None
    vessel: int | None = None
    path_length_px: float | None = None
    path_px: list[Point] | None = None
    subgoals_px: list[Point] | None = None
    terminals_px: list[Point] | None = None


class NodeDoc(_Strict):
    id: int
    xy: Point
    radius: float
    dist_px: float


class EdgeDoc(_Strict):
    u: int
    v: int
    vessel: int
    length_px: float
    polyline: list[Point]
    radii: list[float]


class VesselDoc(_Strict):
    id: int
    parent: int | None
    origin: int
    edges: list[tuple[int, int]]
    length_px: float
    mean_radius_px: float


class GraphDoc(_Strict):
    entry: int
    nodes: list[NodeDoc]
    edges: list[EdgeDoc]
    vessels: list[VesselDoc]


class TubeDoc(_Strict):
    name: str
    points_mm: list[Point3]
    radii_mm: list[float]


class CameraDoc(_Strict):
    """Pinhole camera: x_px = f * X_c / Z_c + c, camera frame from world by R (rows) and t (mm)."""

    width_px: int = Field(gt=0, le=16384)
    height_px: int = Field(gt=0, le=16384)
    focal_px: float = Field(gt=0)
    principal_px: Point
    rotation: tuple[Point3, Point3, Point3]
    translation_mm: Point3


class ThreeDDoc(_Strict):
    """A 3D phantom: the centreline tree in mm (the simulator's lumen) and the camera that images it."""

    tubes: list[TubeDoc]
    camera: CameraDoc
    entry_mm: Point3
    catheter_path_mm: list[Point3] = Field(description="straight catheter back from the ostium, last point = entry")


class PhantomDoc(_Strict):
    format: Literal["gwtool-phantom"] = FORMAT
    version: Literal[1] = VERSION
    name: str
    description: str = ""
    image: FileName | None = Field(None, description="source image file in the folder")
    mask: FileName = Field("mask.png", description="lumen mask, white = lumen")
    mm_per_px: float = Field(ge=MM_PER_PX_MIN, le=MM_PER_PX_MAX)
    depth_mm: float = Field(3.0, gt=0, le=DEPTH_MM_MAX, description="channel depth of a 2D plate")
    entry_px: Point | None = Field(None, description="ostium; None = found automatically")
    entry_direction: Point | None = None
    catheter: CatheterDoc = CatheterDoc()
    params: ParamsDoc = ParamsDoc()
    zones: dict[Literal["proximal", "medial", "distal"], tuple[float, float]] | None = None
    targets: dict[str, TargetDoc] | None = Field(None, max_length=MAX_TARGETS)
    stages: dict[str, list[str]] | None = None
    graph: GraphDoc | None = None
    three_d: ThreeDDoc | None = None

    @field_validator("zones")
    @classmethod
    def _intervals(cls, v):
        for name, (lo, hi) in (v or {}).items():
            if not 0.0 <= lo < hi:
                raise ValueError(f"zone {name} must be an interval 0 <= start < end along the main vessel, "
                                 f"not [{lo}, {hi}]")
        return v
