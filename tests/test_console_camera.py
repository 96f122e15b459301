"""The half-block camera renderer: colours, scaling, aspect ratio."""

from __future__ import annotations

import numpy as np

from console.widgets.camera import HALF_BLOCK, fit_size, half_block_lines, resample


def test_top_pixel_is_foreground_and_bottom_pixel_background():
    rgb = np.zeros((2, 2, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 0, 0)
    rgb[1, 0] = (0, 0, 255)
    rgb[0, 1] = (0, 255, 0)
    rgb[1, 1] = (10, 20, 30)
    lines = half_block_lines(rgb, 2, 1)
    assert len(lines) == 1
    cells = [(seg.text, seg.style) for seg in lines[0] for _ in seg.text]
    assert [t for t, _ in cells] == [HALF_BLOCK, HALF_BLOCK]
    (_, left), (_, right) = cells
    assert left.color.triplet == (255, 0, 0) and left.bgcolor.triplet == (0, 0, 255)
    assert right.color.triplet == (0, 255, 0) and right.bgcolor.triplet == (10, 20, 30)


def test_scaling_keeps_the_aspect_ratio_and_fits_the_panel():
    # 640x480 into 60 columns x 20 lines: 40 pixel rows limit it -> 53 x 40 pixels
    assert fit_size((480, 640), (60, 20)) == (53, 40)
    # a wide panel: the width fits the height
    assert fit_size((100, 100), (200, 10)) == (20, 20)
    lines = half_block_lines(np.zeros((480, 640, 3), np.uint8), 60, 20)
    assert len(lines) == 20
    assert all(sum(s.cell_length for s in line) <= 60 for line in lines)


def test_resample_averages_areas():
    rgb = np.zeros((4, 4, 3), dtype=np.uint8)
    rgb[:2, :2] = 200  # top-left quarter bright
    small = resample(rgb, 2, 2)
    assert small[0, 0].tolist() == [200, 200, 200]
    assert small[1, 1].tolist() == [0, 0, 0]
    big = resample(rgb, 8, 8)  # up-sampling: nearest
    assert big.shape == (8, 8, 3) and big[0, 0, 0] == 200 and big[7, 7, 0] == 0
