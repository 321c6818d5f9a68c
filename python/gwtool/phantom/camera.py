"""Pinhole camera of a 3D phantom: world mm -> image px with perspective (paper: off-centre vessels foreshorten).

x_c = R X + t (camera frame: x right, y down, z forward), u = f x_c / z_c + c_x, v = f y_c / z_c + c_y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gwtool.phantom.schema import CameraDoc


@dataclass
class Camera:
    """Intrinsics (focal length and principal point, px) and pose (rotation rows, translation mm)."""

    width_px: int
    height_px: int
    focal_px: float
    principal_px: np.ndarray
    rotation: np.ndarray  # (3, 3) world -> camera
    translation_mm: np.ndarray  # (3,)

    @classmethod
    def look_at(cls, eye_mm, target_mm, up=(0.0, -1.0, 0.0), width_px: int = 560, height_px: int = 560,
                focal_px: float = 600.0) -> "Camera":
        """A camera at `eye_mm` looking at `target_mm` (principal point at the image centre)."""
        eye, tgt = np.asarray(eye_mm, float), np.asarray(target_mm, float)
        z = tgt - eye
        z /= np.linalg.norm(z)
        x = np.cross(-np.asarray(up, float), z)  # image x right, y down (= -up), z forward
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        rot = np.vstack([x, y, z])
        return cls(width_px, height_px, float(focal_px), np.array([(width_px - 1) / 2, (height_px - 1) / 2]),
                   rot, -rot @ eye)

    def to_camera(self, points_mm) -> np.ndarray:
        return np.asarray(points_mm, float) @ self.rotation.T + self.translation_mm

    def project(self, points_mm) -> np.ndarray:
        """Image px (..., 2) of world points (..., 3) in mm."""
        pc = self.to_camera(points_mm)
        return self.focal_px * pc[..., :2] / pc[..., 2:3] + self.principal_px

    def depth_mm(self, points_mm) -> np.ndarray:
        return self.to_camera(points_mm)[..., 2]

    def mm_per_px_at(self, points_mm) -> np.ndarray:
        """Size of one pixel (mm) on a plane facing the camera through each point."""
        return self.depth_mm(points_mm) / self.focal_px

    @classmethod
    def from_doc(cls, d) -> "Camera":
        return cls(d.width_px, d.height_px, d.focal_px, np.array(d.principal_px, float), np.array(d.rotation, float),
                   np.array(d.translation_mm, float))

    def to_doc(self):
        r = [tuple(round(float(v), 9) for v in row) for row in self.rotation]
        return CameraDoc(width_px=self.width_px, height_px=self.height_px, focal_px=self.focal_px,
                         principal_px=tuple(float(v) for v in self.principal_px), rotation=tuple(r),
                         translation_mm=tuple(round(float(v), 6) for v in self.translation_mm))
