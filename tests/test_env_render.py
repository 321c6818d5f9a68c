"""Focus-window and overview rendering on synthetic masks of known geometry."""

import numpy as np

from gwtool.env.config import EnvConfig
from gwtool.env.render import FocusRenderer, OverviewRenderer, lumen_edges


def _channel():
    # A horizontal channel: rows 100..119 are lumen over the full width (400 px).
    m = np.zeros((300, 400), dtype=bool)
    m[100:120, :] = True
    return m


def test_lumen_edges_are_one_pixel_on_the_wall_and_open_at_the_image_border():
    e = lumen_edges(_channel())
    assert e[100, 5:395].all() and e[119, 5:395].all()
    assert not e[101:119, :].any()  # interior: no edge
    assert not e[:100].any() and not e[120:].any()
    assert e.sum() == 2 * 400  # the vessel leaving the image is not closed by an edge


def test_tip_at_the_window_centre_and_edges_white():
    r = FocusRenderer(_channel())
    wire = np.stack([np.linspace(0.0, 200.0, 60), np.full(60, 110.0)], axis=1)
    f = r.frame(wire, (200.0, 110.0), np.array([[225.0, 110.0]]))
    assert f.shape == (84, 84) and f.dtype == np.uint8
    # The tip pixel sits at the window centre (42, 42) and carries the wire's grey.
    assert f[42, 42] == 128 and f[42, 0] == 128
    # Lumen edges at rows 100 and 119 -> window rows 32 and 51, white across the window except where drawn over.
    assert (f[32] == 255).all() and (f[51] == 255).all()
    # Outside the lumen: black.
    assert (f[:32] == 0).all() and (f[52:] == 0).all()
    # No wire beyond the tip (right half of the centre row), except the disc at x = 225 -> column 67.
    assert (f[42, 46:63] == 0).all()
    assert (f[38:47, 67] == 128).all() and f[42, 72] == 0  # filled disc, radius 4


def test_wire_is_about_three_pixels_wide():
    r = FocusRenderer(_channel())
    wire = np.stack([np.linspace(150.0, 200.0, 20), np.full(20, 110.0)], axis=1)
    f = r.frame(wire, (200.0, 110.0))
    col = f[33:51, 20]
    assert (col == 128).sum() == 3


def test_window_pads_black_beyond_the_image():
    r = FocusRenderer(_channel())
    f = r.frame(np.array([[0.0, 110.0], [2.0, 110.0]]), (2.0, 110.0))
    # Tip at x = 2: window columns 0..39 lie left of the image (x < 0) and are black padding.
    assert (f[:, :39] == 0).all() and (f[:40, :40] == 0).all()
    assert (f[32, 40:] == 255).all()


def test_renderer_follows_the_config():
    cfg = EnvConfig(obs_size=64, wire_grey=90, disc_grey=200, wire_width_px=1)
    r = FocusRenderer(_channel(), cfg)
    f = r.frame(np.array([[150.0, 110.0], [200.0, 110.0]]), (200.0, 110.0), np.array([[210.0, 110.0]]))
    assert f.shape == (64, 64) and f[32, 32] == 90 and f[32, 42] == 200
    assert (f[31, 0:20] == 0).all() and (f[32, 0:20] == 90).all()


def test_overview_draws_goal_tip_and_terminals_in_their_colours():
    o = OverviewRenderer(_channel(), np.array([[0.0, 110.0], [50.0, 110.0]]), scale=1)
    img = o.frame(
        np.array([[0.0, 110.0], [200.0, 110.0]]), (200.0, 110.0), goal_px=(300.0, 110.0), goal_radius_px=5,
        subgoals_px=np.array([[250.0, 110.0]]), reached=np.array([False]), terminals_px=np.array([[100.0, 150.0]]),
        terminal_radius_px=5,
    )
    assert img.shape == (300, 400, 3) and img.dtype == np.uint8
    assert tuple(img[110, 300]) == (20, 170, 40)  # goal green
    assert tuple(img[150, 100]) == (220, 0, 0)  # terminal red
    assert tuple(img[110, 250]) == (240, 200, 0)  # subgoal yellow
    assert img[110, 200, 2] > 150 and img[110, 200, 0] < 100  # tip blue
    assert tuple(img[50, 50]) == (236, 236, 232)  # background outside the lumen
