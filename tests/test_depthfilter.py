"""The depth clean-up's shadow filling (scene/perception/depthfilter.py) on small arrays (fast):
a camera looking straight down at a table 1 m away, rows with the projector's shadow of a near
object on their right."""

import numpy as np

from scene.perception.cloud import Plane
from scene.perception.depthfilter import TableView, fill_holes
from scene.perception.dirt import lab
from scene.perception.params import PerceptionParams

H, W, FB = 10, 40, 45.7
TABLE, ORANGE, WHITE = (150, 140, 120), (220, 120, 40), (240, 240, 240)
SHADOW_ROWS = range(3, 7)


def _table(colour) -> TableView:
    """The table 1 m below a camera looking straight down, of colour `colour` (RGB)."""
    rays = (np.zeros((H, W), np.float32), np.zeros((H, W), np.float32), -np.ones((H, W), np.float32))
    return TableView(Plane(np.array([0.0, 0.0, 1.0]), 0.0, 0), rays, np.array([0.0, 0.0, 1.0]),
                     lab(np.array([colour], np.uint8))[0])


def _scene(b_above: float):
    """Object A (orange, 0.70 m) in cols 0-9, the table (1 m) in 10-15, object B (orange, the
    same colour as A) in 16-24 and a near white object (0.545 m) from col 25. In rows 3-6 the
    near object's shadow hides cols 10-24 (so the run's left end is A); in the other rows B has
    depth `b_above`."""
    rgb = np.zeros((H, W, 3), np.uint8)
    depth = np.zeros((H, W), np.float32)
    rgb[:, :10], depth[:, :10] = ORANGE, 0.70
    rgb[:, 10:16], depth[:, 10:16] = TABLE, 1.0
    rgb[:, 16:25], depth[:, 16:25] = ORANGE, b_above
    rgb[:, 25:], depth[:, 25:] = WHITE, 0.545
    valid = np.ones((H, W), bool)
    valid[SHADOW_ROWS.start:SHADOW_ROWS.stop, 10:25] = False
    table = _table(TABLE)
    return np.where(valid, depth, 0).astype(np.float32), valid, rgb, table


def _fill(depth, valid, rgb, table):
    return fill_holes(depth, valid, 64, 0.02, FB, rgb, PerceptionParams(), table)


def test_past_the_table_a_shadows_object_pixels_are_another_object_not_the_left_end():
    """A shadow run whose left end is an object (A), then table, then object pixels (B, A's
    colour): those took A's depth (gen-0-156: a toy hidden in a cup's shadow got the depth of
    the toy left of the table strip, 8 cm too near, and was a second object). Past the table
    A's surface has ended: B's pixels take B's depth from above and below."""
    depth, valid, rgb, table = _scene(0.78)
    out, filled = _fill(depth, valid, rgb, table)
    rows = slice(SHADOW_ROWS.start, SHADOW_ROWS.stop)
    assert filled[rows, 10:25].all()
    assert np.allclose(out[rows, 10:16], 1.0)           # the table strip: the table's depth
    assert np.allclose(out[rows, 16:25], 0.78)          # B: its own depth, not A's 0.70


def test_a_hidden_pixel_takes_no_depth_nearer_than_the_projector_shadow_allows():
    """The same, B's colour above and below at 0.50 m: a pixel j px left of the near surface
    (0.545 m) lies in its shadow only if it is at least fb / (fb / 0.545 - j) away, so 0.50 m
    is another surface (gen-0-080: a toy in a cup's shadow took the cup's depth through a dark
    pixel of the cup and merged with it): those pixels stay empty."""
    depth, valid, rgb, table = _scene(0.50)
    out, filled = _fill(depth, valid, rgb, table)
    rows = slice(SHADOW_ROWS.start, SHADOW_ROWS.stop)
    assert not filled[rows, 16:25].any()
    assert np.allclose(out[rows, 10:16], 1.0)


def _beside(hole_colour):
    """A near white object (0.55 m) in cols 0-9, a 3 px hole (cols 10-12) showing
    `hole_colour`, an orange object (0.65 m) from col 13; the table 1 m away. The left end is
    nearer: the hole is the white object's grazing silhouette, or the orange one's projector
    shadow on the table between the two."""
    rgb = np.zeros((H, W, 3), np.uint8)
    depth = np.zeros((H, W), np.float32)
    rgb[:, :10], depth[:, :10] = WHITE, 0.55
    rgb[:, 10:13] = hole_colour
    rgb[:, 13:], depth[:, 13:] = ORANGE, 0.65
    valid = depth > 0
    table = _table(TABLE)
    return depth, valid, rgb, table


def test_a_hole_right_of_a_near_object_that_shows_the_table_is_the_table():
    """gen-0-058: the hole between a near cup (left) and a toy (right) is the toy's shadow on
    the table between them; it took the cup's depth as a silhouette, so the cup touched the
    toy all along the strip (the toy's TOU 41 px against 17 in the label image; elsewhere the
    same made false relations)."""
    depth, valid, rgb, table = _beside(TABLE)
    out, filled = _fill(depth, valid, rgb, table)
    assert filled[:, 10:13].all() and np.allclose(out[:, 10:13], 1.0)
    # the white object's own colour in the hole: its silhouette, filled with its depth
    depth, valid, rgb, table = _beside(WHITE)
    out, filled = _fill(depth, valid, rgb, table)
    assert filled[:, 10:13].all() and np.allclose(out[:, 10:13], 0.55)


def test_beside_the_table_a_shadow_pixel_nearer_in_colour_to_the_object_above_than_to_the_table_is_the_objects():
    """gen-0-093: a dark table, and the strip of a grey cup behind a near white one, all in the
    near cup's shadow with the table at the run's left end. The strip's shaded grey is within
    `fill_chroma` of the dark table's colour, so it was filled as table and the cup's edge
    against the near one was lost (its ratio 0.83 seen as 0.69). The strip's pixels above and
    below it with depth are nearer its colour than the table is: it takes their depth. The
    table's own pixels in the same shadow stay table."""
    dark, grey = (90, 78, 64), (83, 83, 80)
    rgb = np.zeros((H, W, 3), np.uint8)
    depth = np.zeros((H, W), np.float32)
    rgb[:, :10], depth[:, :10] = dark, 1.0
    rgb[:, 10:15], depth[:, 10:15] = grey, 0.80
    rgb[:, 15:], depth[:, 15:] = WHITE, 0.545
    valid = np.ones((H, W), bool)
    valid[SHADOW_ROWS.start:SHADOW_ROWS.stop, 5:15] = False
    table = _table(dark)
    params = PerceptionParams()
    assert np.linalg.norm((lab(np.array([grey], np.uint8))[0] - table.chroma)
                          * [params.dirt_lightness_weight, 1, 1]) < params.fill_chroma
    out, filled = _fill(np.where(valid, depth, 0).astype(np.float32), valid, rgb, table)
    rows = slice(SHADOW_ROWS.start, SHADOW_ROWS.stop)
    assert filled[rows, 5:15].all()
    assert np.allclose(out[rows, 5:10], 1.0)            # the table in the shadow: the table
    assert np.allclose(out[rows, 10:15], 0.80)          # the grey strip: its own depth
