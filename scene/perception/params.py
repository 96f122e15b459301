"""Perception parameters, with defaults that suit the Drake world's 640x480 camera.

Pixel counts (cluster size, dirt threshold) are given at 640x480 and scaled by the
frame's pixel count, as the paper's "100 green pixels at the Kinect's 640x480" asks.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from planning.errors import InputError

REFERENCE_PIXELS = 640 * 480

# The green of the dirt patches (models/objects/cup.sdf: diffuse 0.118 0.667 0.157) and a
# darker and a lighter shade of it (shaded sides, specular highlights), in sRGB 0..255.
DEFAULT_DIRT_COLOURS: tuple[tuple[int, int, int], ...] = (
    (30, 170, 40),
    (15, 90, 20),
    (110, 220, 115),
)
# Colours that are not dirt: white/grey cup walls, the grey table, red straws, wood, and the
# toys' yellow (lit, saturated in a highlight, shaded), orange and purple.
DEFAULT_CLEAN_COLOURS: tuple[tuple[int, int, int], ...] = (
    (242, 242, 237),
    (184, 184, 179),
    (110, 110, 105),
    (40, 40, 40),
    (217, 38, 38),
    (150, 110, 70),
    (40, 60, 160),
    (250, 209, 26),
    (255, 250, 40),
    (150, 125, 15),
    (242, 115, 13),
    (128, 51, 178),
)


@dataclass(frozen=True)
class PerceptionParams:
    """Every threshold perception uses; lengths in metres, pixel counts at 640x480."""

    seed: int = 0                       # RANSAC sampling (same seed -> same planes)
    min_depth: float = 0.05             # depth outside [min, max] is no return
    max_depth: float = 5.0
    # depth clean-up (depthfilter.py): holes of a row up to this long (at 640 wide) are filled
    fill_max_px: int = 64
    sensor_baseline: float = 0.075      # the depth sensor's projector-camera baseline (m), image +x
    fill_chroma: float = 12.0           # a shadow pixel this near the table's colour (Lab) is table
    fill_table_saturation: float = 20.0  # ... nor, beside a cup's unsaturated colour, one whose Lab chroma exceeds the table's by more (0: off)
    fill_object_colour: float = 0.5     # ... nor, beside a table end, one whose object above or below is nearer its colour than this times the table's (0: off)
    fill_same_rel: float = 0.02         # hole ends this close (relative) are one surface: interpolate
    smooth_ksize: int = 5               # median filter size (0: none) ...
    smooth_min_noise: float = 0.0002    # ... applied when the estimated depth noise exceeds this (m)
    # table plane (RANSAC on a subsample, refined by least squares on all inliers)
    plane_threshold: float = 0.006      # inlier distance
    plane_iterations: int = 256
    plane_sample: int = 4000            # RANSAC runs on about this many points (a strided subsample)
    plane_max_tilt_deg: float = 20.0    # the table is horizontal in the world frame
    plane_min_inliers: float = 0.05     # fraction of valid pixels that must lie on the table
    table_margin: float = 0.01          # points this far outside the table's hull still count
    # the region of the table (world x, y) where objects are looked for: the workspace the
    # arm reaches, with a margin; it keeps the arm's base and the dishwasher's contents out
    workspace_min: tuple[float, float] = (0.15, -0.42)
    workspace_max: tuple[float, float] = (0.90, 0.42)
    # the band above the table in which table objects live
    min_height: float = 0.006           # below: the table itself (and noise)
    max_height: float = 0.15            # above: the arm, the hand and a lifted object
    overhang_max_height: float = 0.25   # an object's part up to this high (a straw) still hides what is behind
    # organised Euclidean clustering: neighbours closer than abs + rel * depth are connected
    cluster_abs: float = 0.004
    cluster_rel: float = 0.006
    min_cluster_pixels: int = 120       # at 640x480
    # a piece under the minimum size (at least attach_min_pixels) is the segment's it was cut from
    # by something nearer (perceive._attach_small): its pixels within attach_max_gap in 3-D (0:
    # off) of the segment's, looked for up to attach_reach_px away (at 640 px wide) beyond a
    # pixel at least attach_behind nearer than the piece (0: anywhere); attach_rounds times
    attach_max_gap: float = 0.015
    attach_reach_px: float = 10.0
    attach_rounds: int = 2
    attach_behind: float = 0.01
    attach_min_pixels: int = 30         # at 640x480
    # pieces under the size cut of one toy's colour, together this many (at 640x480) and one toy
    # no segment holds, are a segment (perceive._toy_pieces; 0: off)
    toy_piece_pixels: int = 80
    # two segments of one toy kind that pixels of a toy's colour in no segment, not proven table,
    # connect within this many px (at 640x480) are one toy when they fit one (oversize.bridged_groups; 0: off)
    toy_bridge_px: float = 40.0
    max_object_extent: float = 0.30     # wider (in x or y) is not a graspable object
    # touching objects (split.py): a segment's footprint on the table, on a grid of split_grid,
    # is split when it holds two or more cores (cells split_core from its edge) of split_core_cells
    split_grid: float = 0.002
    split_core: float = 0.02
    split_core_cells: int = 24
    # occlusion
    occlusion_margin: float = 0.005     # the occluder's touching pixels must be this much nearer
    gap_bridge_px: float = 1.0          # TOU/TOT on segments grown this far across the sensor's gaps
    outline_rounds: int = 2             # TOT/TOU on the segments' outlines smoothed by this many 3x3 majority rounds
    contact_table_chroma: float = 5.0   # a contact only through outline pixels this near the table's colour (Lab) is none (0: off)
    edge_inward_px: int = 3             # a pair the edge's depths leave undecided: compared this far inside
    edge_inward_margin: float = 0.01    # ... where the occluder must be this much nearer
    piece_max_gap: float = 0.02         # a piece above the table in no segment is the touching segment's this near in depth (0: off)
    join_fragments: bool = True         # pieces of one object a nearer one cuts in two are joined (oversize.py)
    merge_ratio: float = 0.5            # the paper's merge rule
    merge_distance: float = 0.08
    close_join_m: float = 0.04          # touching segments with centroids this close (x, y) are one object
    # a segment that cannot be a whole object (its footprint this small, 2nd to 98th percentile,
    # its lowest point this far above the table: a mug's handle seen apart from its body, a
    # straw's top) joins the object it borders most that it fits one object with
    part_max_extent: float = 0.035
    part_min_lift: float = 0.012
    # dirt: a pixel is green when its nearest colour prototype (CIE Lab) is a dirt prototype
    dirt_colours: tuple[tuple[int, int, int], ...] = DEFAULT_DIRT_COLOURS
    clean_colours: tuple[tuple[int, int, int], ...] = DEFAULT_CLEAN_COLOURS
    dirt_max_distance: float = 60.0     # and no farther from it than this (Lab units)
    dirt_lightness_weight: float = 0.35  # shading changes L* much more than the hue
    # seen dirty at this many green pixels at 640x480: the paper's 100 (its camera, its dirt)
    # misses patches this camera sees in part; 40 is twice the most a clean cup shows here
    # (docs/perception.md, "Dirt seen in part")
    dirty_pixels: int = 40
    # whose dirt (dirt.patch_counts): a patch's pixels no segment holds go to the cup whose surface
    # is this near the patch's depth; a patch measured less than dirt_unmeasured is the farthest cup's
    dirt_owner_depth: float = 0.06
    dirt_unmeasured: float = 0.5        # (0: off, each segment counts its own green pixels)

    def __post_init__(self):
        checks = [
            ("min_depth", self.min_depth >= 0),
            ("max_depth", self.max_depth > self.min_depth),
            ("fill_max_px", self.fill_max_px >= 0),
            ("fill_same_rel", self.fill_same_rel >= 0),
            ("sensor_baseline", self.sensor_baseline >= 0),
            ("fill_chroma", self.fill_chroma >= 0),
            ("fill_table_saturation", self.fill_table_saturation >= 0),
            ("fill_object_colour", 0 <= self.fill_object_colour <= 1),
            ("smooth_ksize", self.smooth_ksize in (0, 1, 3, 5)),
            ("smooth_min_noise", self.smooth_min_noise >= 0),
            ("plane_threshold", self.plane_threshold > 0),
            ("plane_iterations", self.plane_iterations >= 1),
            ("plane_sample", self.plane_sample >= 3),
            ("plane_max_tilt_deg", 0 <= self.plane_max_tilt_deg <= 90),
            ("plane_min_inliers", 0 <= self.plane_min_inliers <= 1),
            ("min_height", self.min_height >= 0),
            ("max_height", self.max_height > self.min_height),
            ("overhang_max_height", self.overhang_max_height >= self.max_height),
            ("cluster_abs", self.cluster_abs > 0),
            ("cluster_rel", self.cluster_rel >= 0),
            ("min_cluster_pixels", self.min_cluster_pixels >= 1),
            ("attach_max_gap", self.attach_max_gap >= 0),
            ("attach_reach_px", self.attach_reach_px >= 1),
            ("attach_rounds", self.attach_rounds >= 0),
            ("attach_behind", self.attach_behind >= 0),
            ("attach_min_pixels", self.attach_min_pixels >= 1),
            ("toy_piece_pixels", self.toy_piece_pixels >= 0),
            ("toy_bridge_px", 0 <= self.toy_bridge_px <= 200),
            ("max_object_extent", self.max_object_extent > 0),
            ("split_grid", self.split_grid > 0),
            ("split_core", self.split_core > 0),
            ("split_core_cells", self.split_core_cells >= 1),
            ("workspace_max", all(b > a for a, b in zip(self.workspace_min, self.workspace_max))),
            ("merge_ratio", 0 <= self.merge_ratio <= 1),
            ("gap_bridge_px", 0 <= self.gap_bridge_px <= 8),
            ("outline_rounds", self.outline_rounds >= 0),
            ("contact_table_chroma", self.contact_table_chroma >= 0),
            ("edge_inward_px", self.edge_inward_px >= 0),
            ("edge_inward_margin", self.edge_inward_margin >= 0),
            ("piece_max_gap", self.piece_max_gap >= 0),
            ("merge_distance", self.merge_distance >= 0),
            ("close_join_m", self.close_join_m >= 0),
            ("part_max_extent", self.part_max_extent >= 0),
            ("part_min_lift", self.part_min_lift >= 0),
            ("dirt_colours", len(self.dirt_colours) >= 1),
            ("dirt_max_distance", self.dirt_max_distance > 0),
            ("dirty_pixels", self.dirty_pixels >= 1),
            ("dirt_owner_depth", self.dirt_owner_depth >= 0),
            ("dirt_unmeasured", 0 <= self.dirt_unmeasured <= 1),
        ]
        for name, ok in checks:
            if not ok:
                rule = f" (must be {RULES[name].format_map(vars(self))})" if name in RULES else ""
                raise InputError("perception parameters", name, f"invalid value {getattr(self, name)!r}{rule}")

    def scaled_pixels(self, count: int, height: int, width: int) -> int:
        """A pixel count given at 640x480, scaled to a frame of height x width."""
        return max(1, int(round(count * (height * width) / REFERENCE_PIXELS)))

    def with_changes(self, **changes) -> "PerceptionParams":
        known = {f.name for f in fields(self)}
        for k in changes:
            if k not in known:
                raise InputError("perception parameters", k, "unknown parameter")
        return replace(self, **changes)


# What each check of `PerceptionParams.__post_init__` asks, for its error message (formatted
# with the parameters' values: a rule that names another field shows that field's value).
RULES: dict[str, str] = {
    "min_depth": ">= 0", "max_depth": "> min_depth = {min_depth}", "fill_max_px": ">= 0",
    "fill_same_rel": ">= 0", "sensor_baseline": ">= 0", "fill_chroma": ">= 0", "fill_table_saturation": ">= 0",
    "fill_object_colour": "in 0..1", "smooth_ksize": "0, 1, 3 or 5", "smooth_min_noise": ">= 0",
    "plane_threshold": "> 0", "plane_iterations": ">= 1", "plane_sample": ">= 3",
    "plane_max_tilt_deg": "in 0..90", "plane_min_inliers": "in 0..1", "min_height": ">= 0",
    "max_height": "> min_height = {min_height}", "overhang_max_height": ">= max_height = {max_height}",
    "cluster_abs": "> 0", "cluster_rel": ">= 0", "min_cluster_pixels": ">= 1", "attach_max_gap": ">= 0",
    "attach_reach_px": ">= 1", "attach_rounds": ">= 0", "attach_behind": ">= 0", "attach_min_pixels": ">= 1",
    "toy_piece_pixels": ">= 0", "toy_bridge_px": "in 0..200", "max_object_extent": "> 0", "split_grid": "> 0",
    "split_core": "> 0", "split_core_cells": ">= 1",
    "workspace_max": "greater than workspace_min = {workspace_min} in x and in y", "merge_ratio": "in 0..1",
    "gap_bridge_px": "in 0..8", "outline_rounds": ">= 0", "contact_table_chroma": ">= 0", "edge_inward_px": ">= 0",
    "edge_inward_margin": ">= 0", "piece_max_gap": ">= 0", "merge_distance": ">= 0", "close_join_m": ">= 0",
    "part_max_extent": ">= 0", "part_min_lift": ">= 0", "dirt_colours": "at least one colour",
    "dirt_max_distance": "> 0", "dirty_pixels": ">= 1", "dirt_owner_depth": ">= 0", "dirt_unmeasured": "in 0..1",
}


__all__ = ["PerceptionParams", "REFERENCE_PIXELS", "DEFAULT_DIRT_COLOURS", "DEFAULT_CLEAN_COLOURS", "RULES"]
