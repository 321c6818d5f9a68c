"""Registration of a camera to a phantom: the homography from camera pixels to phantom image pixels.

The phantom plate is flat, so one homography maps the camera's view of it onto the phantom's image
(for 3D phantoms: onto the phantom camera's image, where their mask and targets live). It comes from
four or more marked point pairs (cv2.getPerspectiveTransform / findHomography) or from an automatic
match of ORB features between the phantom's photograph and a camera frame, filtered by Lowe's ratio
test and RANSAC. A registration is saved as a small validated YAML file (format below) that names the
phantom it belongs to.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from gwtool.errors import GwtoolError, validation_message
from gwtool.fileio import atomic_write_text
from gwtool.phantom.image_io import read_image
from gwtool.phantom.render import render_photo
from gwtool.yamlio import read_mapping

FORMAT = "gwtool-registration"
VERSION = 1
MIN_INLIERS = 12  # automatic matches needed before a homography is trusted


def reference_image(phantom) -> np.ndarray:
    """The phantom's photograph as BGR uint8 of the mask's size: its source image, else a photo rendered from the mask."""
    mask = np.asarray(phantom.mask, dtype=bool)
    doc = getattr(phantom, "doc", None)
    folder = getattr(phantom, "folder", None)
    name = getattr(doc, "image", None) or "image.png"
    if folder is not None and (Path(folder) / name).is_file():
        img = read_image(Path(folder) / name)
        if img.shape[:2] == mask.shape:
            if img.ndim == 2:
                img = np.repeat(img[..., None], 3, axis=2)
            return (np.clip(img[..., ::-1], 0, 1) * 255 + 0.5).astype(np.uint8)

    return np.ascontiguousarray(render_photo(mask.astype(np.float32))[..., ::-1])


class RegistrationDoc(BaseModel):
    """registration.yaml: which phantom, frame sizes, the camera->phantom homography and how it was found."""

    model_config = ConfigDict(extra="forbid")

    format: Literal["gwtool-registration"] = FORMAT
    version: Literal[1] = VERSION
    phantom: str
    phantom_hash: str = ""
    phantom_size_px: tuple[int, int]  # (width, height)
    camera_size_px: tuple[int, int]
    homography: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
    method: Literal["points", "orb"]
    rms_px: float = Field(ge=0)  # reprojection error of the points / inliers, phantom px
    inliers: int = Field(ge=4)
    camera_points_px: list[tuple[float, float]] | None = None
    phantom_points_px: list[tuple[float, float]] | None = None

    @field_validator("homography")
    @classmethod
    def _invertible(cls, h):
        m = np.asarray(h, float)
        if not np.all(np.isfinite(m)) or abs(np.linalg.det(m)) < 1e-12:
            raise ValueError("homography must be finite and invertible")
        return h


class Registration:
    """Camera px <-> phantom px through a homography H (camera -> phantom)."""

    def __init__(self, H: np.ndarray, camera_size: tuple[int, int], phantom_size: tuple[int, int], method: str,
                 rms_px: float, inliers: int, phantom_id: str = "", phantom_hash: str = "",
                 camera_points: np.ndarray | None = None, phantom_points: np.ndarray | None = None) -> None:
        self.H = np.asarray(H, np.float64) / float(H[2, 2])
        self.H_inv = np.linalg.inv(self.H)
        self.camera_size = tuple(int(v) for v in camera_size)
        self.phantom_size = tuple(int(v) for v in phantom_size)
        self.method, self.rms_px, self.inliers = method, float(rms_px), int(inliers)
        self.phantom_id, self.phantom_hash = phantom_id, phantom_hash
        self.camera_points, self.phantom_points = camera_points, phantom_points

    # -- construction ---------------------------------------------------------------------------------
    @classmethod
    def from_points(cls, camera_px, phantom_px, camera_size, phantom) -> "Registration":
        """From marked pairs: four give the exact perspective transform, more a least-squares homography."""
        cam = np.asarray(camera_px, np.float64).reshape(-1, 2)
        ph = np.asarray(phantom_px, np.float64).reshape(-1, 2)
        if len(cam) != len(ph) or len(cam) < 4:
            raise GwtoolError(f"registration needs at least four point pairs, got {len(cam)} camera and {len(ph)} phantom points")
        if len(cam) == 4:
            H = cv2.getPerspectiveTransform(cam.astype(np.float32), ph.astype(np.float32)).astype(np.float64)
        else:
            H, _ = cv2.findHomography(cam, ph, 0)
        if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
            raise GwtoolError("the marked points do not define a homography (three of them on one line?)")
        rms = _rms(H, cam, ph)
        return cls(H, camera_size, _size(phantom), "points", rms, len(cam), str(phantom.id), str(phantom.hash), cam, ph)

    @classmethod
    def auto(cls, frame: np.ndarray, phantom, n_features: int = 5000, ratio: float = 0.75,
             ransac_px: float = 3.0, refine: bool = True) -> "Registration":
        """Match ORB features of the phantom's photograph and `frame` (BGR), RANSAC a homography, then refine it
        on the whole image by enhanced-correlation maximisation (cv2.findTransformECC), which is sub-pixel
        where features are few (a smooth plate; the vessels' bifurcations carry most of the matches)."""
        ref = _grey(reference_image(phantom))
        img = _grey(frame)
        orb = cv2.ORB_create(nfeatures=n_features, scaleFactor=1.2, nlevels=8, fastThreshold=10)
        kp_r, des_r = orb.detectAndCompute(ref, None)
        kp_c, des_c = orb.detectAndCompute(img, None)
        if des_r is None or des_c is None or len(kp_r) < MIN_INLIERS or len(kp_c) < MIN_INLIERS:
            raise GwtoolError("automatic registration found too few features; mark four points instead "
                              "(gwtool camera register --points)")
        pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(des_c, des_r, k=2)
        good = [m[0] for m in pairs if len(m) == 2 and m[0].distance < ratio * m[1].distance]
        if len(good) < MIN_INLIERS:
            raise GwtoolError(f"automatic registration found only {len(good)} distinctive matches; mark four points "
                              "instead (gwtool camera register --points)")
        cam = np.float64([kp_c[m.queryIdx].pt for m in good])
        ph = np.float64([kp_r[m.trainIdx].pt for m in good])
        H, inl = cv2.findHomography(cam, ph, cv2.RANSAC, ransac_px, maxIters=5000, confidence=0.999)
        n = int(inl.sum()) if inl is not None else 0
        if H is None or n < MIN_INLIERS:
            raise GwtoolError(f"automatic registration: only {n} consistent matches; mark four points instead "
                              "(gwtool camera register --points)")
        keep = inl.ravel().astype(bool)
        H, _ = cv2.findHomography(cam[keep], ph[keep], 0)
        if refine:
            near = cv2.dilate(np.asarray(phantom.mask, np.uint8), np.ones((15, 15), np.uint8))
            H = _refine_ecc(H, ref, img, near)
        h, w = img.shape[:2]
        return cls(H, (w, h), _size(phantom), "orb", _rms(H, cam[keep], ph[keep]), n, str(phantom.id), str(phantom.hash))

    # -- mapping -----------------------------------------------------------------------------------------
    def to_phantom(self, camera_px) -> np.ndarray:
        p = np.asarray(camera_px, np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, self.H).reshape(-1, 2)

    def to_camera(self, phantom_px) -> np.ndarray:
        p = np.asarray(phantom_px, np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, self.H_inv).reshape(-1, 2)

    def warp(self, frame: np.ndarray, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
        """The frame resampled onto the phantom's image grid."""
        return cv2.warpPerspective(frame, self.H, self.phantom_size, flags=interpolation, borderMode=cv2.BORDER_REPLICATE)

    def camera_px_per_phantom_px(self) -> float:
        """Camera pixels per phantom pixel at the phantom's centre (the camera's resolution on the plate)."""
        w, h = self.phantom_size
        c = np.array([[w / 2, h / 2], [w / 2 + 1, h / 2], [w / 2, h / 2 + 1]])
        q = self.to_camera(c)
        jx, jy = q[1] - q[0], q[2] - q[0]
        return float(np.sqrt(abs(jx[0] * jy[1] - jx[1] * jy[0])))

    def check_phantom(self, phantom, source: object = None) -> None:
        """GwtoolError unless this registration was made for `phantom` (id, content hash, image size)."""
        if self.phantom_id and self.phantom_id != str(phantom.id):
            raise GwtoolError(f"registration is for phantom {self.phantom_id!r}, not {phantom.id!r}", source)
        if self.phantom_hash and getattr(phantom, "hash", "") and self.phantom_hash != phantom.hash:
            raise GwtoolError("registration was made for another version of this phantom (hash differs)", source)
        if self.phantom_size != _size(phantom):
            raise GwtoolError(f"registration is for a {self.phantom_size} px phantom image, this one is {_size(phantom)}", source)

    # -- files -------------------------------------------------------------------------------------------
    def to_doc(self) -> RegistrationDoc:
        pts = (lambda a: None if a is None else [tuple(float(v) for v in p) for p in a])
        return RegistrationDoc(phantom=self.phantom_id, phantom_hash=self.phantom_hash, phantom_size_px=self.phantom_size,
                               camera_size_px=self.camera_size, homography=tuple(tuple(float(v) for v in r) for r in self.H),
                               method=self.method, rms_px=self.rms_px, inliers=self.inliers,
                               camera_points_px=pts(self.camera_points), phantom_points_px=pts(self.phantom_points))

    def save(self, path: str | Path) -> Path:
        atomic_write_text(path, yaml.safe_dump(self.to_doc().model_dump(mode="json"), sort_keys=False))
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> "Registration":
        """Read registration.yaml; GwtoolError naming the file and the field for anything invalid."""
        try:
            doc = RegistrationDoc.model_validate(read_mapping(path, "registration"))
        except ValidationError as exc:
            raise GwtoolError(f"registration: {validation_message(exc)}", path) from None
        cam = None if doc.camera_points_px is None else np.asarray(doc.camera_points_px, float)
        ph = None if doc.phantom_points_px is None else np.asarray(doc.phantom_points_px, float)
        return cls(np.asarray(doc.homography, float), doc.camera_size_px, doc.phantom_size_px, doc.method, doc.rms_px,
                   doc.inliers, doc.phantom, doc.phantom_hash, cam, ph)


def _size(phantom) -> tuple[int, int]:
    h, w = np.asarray(phantom.mask).shape
    return (int(w), int(h))


def _grey(img: np.ndarray) -> np.ndarray:
    g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
    return cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(g.astype(np.uint8))


def _refine_ecc(H: np.ndarray, ref: np.ndarray, img: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """H (camera -> phantom) refined by ECC on the grey images around the vessels (`mask`, phantom grid);
    the feature estimate if ECC does not converge or moves the plate implausibly far (> 5 px)."""
    warp = np.linalg.inv(H)
    warp = warp_first = warp / warp[2, 2]  # ECC's warp maps template (phantom) px to input (camera) px
    h, w = img.shape[:2]
    # The mask selects input (camera) pixels: the vessels' neighbourhood seen through the first estimate.
    near = cv2.warpPerspective(mask, warp, (w, h), flags=cv2.INTER_NEAREST)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-6)
    try:
        _, warp = cv2.findTransformECC(ref.astype(np.float32), img.astype(np.float32), warp.astype(np.float32),
                                       cv2.MOTION_HOMOGRAPHY, criteria, near, 5)
    except cv2.error:
        return H
    refined = np.linalg.inv(warp.astype(np.float64))
    refined /= refined[2, 2]
    pw, ph = mask.shape[1], mask.shape[0]
    corners = np.float64([[0, 0], [pw, 0], [pw, ph], [0, ph]]).reshape(-1, 1, 2)  # the phantom image's corners
    shift = cv2.perspectiveTransform(cv2.perspectiveTransform(corners, warp_first), refined) - corners
    return refined if np.abs(shift).max() <= 5.0 else H


def _rms(H: np.ndarray, cam: np.ndarray, ph: np.ndarray) -> float:
    proj = cv2.perspectiveTransform(cam.reshape(-1, 1, 2), H).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((proj - ph) ** 2, axis=1))))
