"""gwtool.polyline (and the generators' spline) against polylines of known length: an L shape, a circle in 3D."""

from __future__ import annotations

import numpy as np
import pytest

from gwtool.phantom.generate import spline_through
from gwtool.polyline import arc_length, points_at, resample_even, resample_from_start

L_SHAPE = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])  # 3 along x, then 4 along y: length 7


def test_arc_length_and_points_at():
    np.testing.assert_allclose(arc_length(L_SHAPE), [0.0, 3.0, 7.0])
    np.testing.assert_allclose(points_at(L_SHAPE, [0.0, 1.5, 5.0, 7.0, 9.0]),
                               [[0, 0], [1.5, 0], [3, 2], [3, 4], [3, 4]])  # clamped beyond the end


def test_points_at_extrapolated_is_the_one_used_by_the_catheter_and_the_drive_line():
    """Straight on beyond both ends along the end segments; the catheter and the whole wire's drive line
    lay the wire through this one definition."""
    from gwtool.rodsim import Catheter
    from gwtool.rodsim.whole_wire import DriveLine

    s = [-2.0, 1.5, 5.0, 9.0]
    want = [[-2, 0], [1.5, 0], [3, 2], [3, 6]]
    np.testing.assert_allclose(points_at(L_SHAPE, s, extrapolate=True), want)
    path3 = np.column_stack([L_SHAPE, np.zeros(3)])
    np.testing.assert_allclose(Catheter(path3).points_at(np.array(s))[:, :2], want)
    line = DriveLine(path3, 0.0, 1.0, 7.0, 1.0, 0.9)
    np.testing.assert_allclose(line.point(s)[:, :2], want)


def test_resample_even_keeps_both_ends_and_spaces_evenly():
    p = resample_even(L_SHAPE, 1.0)
    assert len(p) == 8 and np.allclose(p[0], L_SHAPE[0]) and np.allclose(p[-1], L_SHAPE[-1])
    np.testing.assert_allclose(np.diff(arc_length(p)), 1.0)
    q = resample_even(L_SHAPE, 0.9)  # 7 / 0.9 = 7.8 -> 8 gaps of 0.875
    np.testing.assert_allclose(np.diff(points_at(L_SHAPE, np.linspace(0, 7, 9))[:, 0]), np.diff(q[:, 0]))
    assert len(resample_even(L_SHAPE, 10.0)) == 2


def test_resample_from_start_end_only_on_the_grid():
    assert len(resample_from_start(L_SHAPE, 1.0)) == 7  # 0..6
    assert len(resample_from_start(L_SHAPE, 1.0, include_end=True)) == 8  # 0..7
    np.testing.assert_allclose(resample_from_start(L_SHAPE, 2.5), [[0, 0], [2.5, 0], [3, 2]])


def test_spline_through_a_circle_in_3d():
    """Control points on a circle of radius 10 tilted out of plane: the spline stays on it and its
    samples are `step` apart along the arc."""
    a = np.linspace(0, np.pi, 9)
    ctrl = np.column_stack([10 * np.cos(a), 10 * np.sin(a), 3 * np.sin(a)])
    pts = spline_through(ctrl, 0.5)
    assert pts.shape[1] == 3
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 10.0, atol=0.02)
    np.testing.assert_allclose(np.diff(arc_length(pts)), 0.5, rtol=1e-3)
    length = arc_length(spline_through(ctrl, 0.01))[-1]
    exact = arc_length(np.column_stack([10 * np.cos(t := np.linspace(0, np.pi, 200001)), 10 * np.sin(t),
                                        3 * np.sin(t)]))[-1]
    assert length == pytest.approx(exact, rel=2e-3)
