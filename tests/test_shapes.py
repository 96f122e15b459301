"""scene/shapes.py: the objects' solids held to their model files, the signed distances, the
outlines on the table and the gap between them (what the loader's overlap test uses)."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from scene import shapes
from scene.layout import MODELS
from scene.scenario import MIN_GAP_M, ObjectSpec, footprint_gap, object_footprint, parse_scenario


def _sdf_parts(name: str, prefix: str = "") -> dict:
    """name -> (pose xyz, rpy, geometry element) of the visuals of a model file."""
    root = ET.parse(MODELS / "objects" / name).getroot()
    out = {}
    for v in root.iter("visual"):
        if not v.get("name").startswith(prefix):
            continue
        pose = [float(x) for x in v.find("pose").text.split()]
        out[v.get("name")] = (pose[:3], pose[3:], v.find("geometry")[0])
    return out


def test_the_cup_is_the_model_files_frustum():
    verts = [[float(x) for x in line.split()[1:]] for line in (MODELS / "objects" / "cup_frustum.obj").read_text().splitlines()
             if line.startswith("v ")]
    v = np.array(verts)
    bottom, top = v[np.isclose(v[:, 2], v[:, 2].min())], v[np.isclose(v[:, 2], v[:, 2].max())]
    assert np.hypot(bottom[:, 0], bottom[:, 1]).max() == pytest.approx(shapes.CUP_BOTTOM_RADIUS, abs=2e-4)
    assert np.hypot(top[:, 0], top[:, 1]).max() == pytest.approx(shapes.CUP_RADIUS, abs=2e-4)
    assert v[:, 2].max() - v[:, 2].min() == pytest.approx(shapes.CUP_HEIGHT, abs=1e-4)


def test_handle_and_toys_are_their_model_files():
    handle = _sdf_parts("cup.sdf", "handle_")
    assert len(handle) == len(shapes.HANDLE)
    for (xyz, rpy, geom), box in zip(handle.values(), shapes.HANDLE):
        assert geom.tag == "box" and rpy == [0, 0, 0]
        assert xyz == pytest.approx(box.c) and [float(s) for s in geom.find("size").text.split()] == pytest.approx(box.size)
    reach = max(b.c[1] + b.size[1] / 2 for b in shapes.HANDLE)
    assert reach == pytest.approx(shapes.HANDLE_REACH)
    for shape, prims in shapes.TOY_PARTS.items():
        parts = list(_sdf_parts(f"toy_{shape}.sdf").values())
        assert len(parts) == len(prims), shape
        for (xyz, rpy, geom), p in zip(parts, prims):
            if geom.tag == "box":
                assert xyz == pytest.approx(p.c) and [float(s) for s in geom.find("size").text.split()] == pytest.approx(p.size)
            elif geom.tag == "sphere":
                assert xyz == pytest.approx(p.c) and float(geom.find("radius").text) == pytest.approx(p.r)
            else:                          # a cylinder: a frustum with equal radii about the part's own z
                r, length = float(geom.find("radius").text), float(geom.find("length").text)
                assert (p.r0, p.r1) == pytest.approx((r, r))
                centre = np.asarray(p.t) + np.asarray(p.R) @ np.array([0, 0, (p.z0 + p.z1) / 2])
                assert centre == pytest.approx(xyz) and p.z1 - p.z0 == pytest.approx(length)
        top = max(float(np.max(p.samples(0.002)[:, 2])) for p in prims)
        assert top == pytest.approx(shapes.HEIGHT[shape], abs=1e-3)


def test_signed_distances_and_the_volume_centroid():
    cup = shapes.solid("cup", 0.5, 0.0, 0.0)
    slope = math.atan((shapes.CUP_RADIUS - shapes.CUP_BOTTOM_RADIUS) / shapes.CUP_HEIGHT)
    # inside: minus the distance to the nearest face (here the side, 3.7 cm from the axis)
    assert cup.sdf(np.array([[0.5, 0.0, 0.05]]))[0] == pytest.approx(-shapes.cup_radius_at(0.05) * math.cos(slope))
    assert cup.sdf(np.array([[0.5, 0.0, 0.2]]))[0] == pytest.approx(0.2 - shapes.CUP_HEIGHT)
    assert cup.sdf(np.array([[0.6, 0.0, 0.02]]))[0] == pytest.approx((0.1 - shapes.cup_radius_at(0.02)) * math.cos(slope),
                                                                      abs=2e-4)
    r0, r1, h = shapes.CUP_BOTTOM_RADIUS, shapes.CUP_RADIUS, shapes.CUP_HEIGHT
    z_bar = h * (r0 ** 2 + 2 * r0 * r1 + 3 * r1 ** 2) / (4 * (r0 ** 2 + r0 * r1 + r1 ** 2))   # a frustum's
    assert cup.centroid(0.002) == pytest.approx([0.5, 0.0, z_bar], abs=5e-4)
    block = shapes.solid("block", 0.4, 0.1, 30.0)
    assert block.centroid(0.002) == pytest.approx([0.4, 0.1, 0.03], abs=5e-4)


def test_a_lying_cup_rests_on_its_lowest_line():
    s = shapes.solid("cup", 0.5, 0.0, 90.0, lying=True)
    p = s.samples(0.002)
    assert p[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert p[:, 1].max() - p[:, 1].min() == pytest.approx(shapes.CUP_HEIGHT + 2 * 0.04 * math.sin(shapes.lying_tilt()),
                                                         abs=2e-3)       # its axis along y (yaw 90)


def test_outlines_are_exact_for_discs_and_follow_the_shapes():
    a = ObjectSpec(name="a", x=0.5, y=0.0)
    for d in (0.0805, 0.081, 0.09):
        b = ObjectSpec(name="b", x=0.5, y=d)
        assert footprint_gap(a, b) == pytest.approx(d - 2 * shapes.CUP_RADIUS, abs=1e-12)
    # a block's square: face to face 1 mm apart is allowed, corner to corner it is closer than its circle says
    b1 = ObjectSpec(name="b1", kind="toy", shape="block", x=0.5, y=0.0)
    b2 = ObjectSpec(name="b2", kind="toy", shape="block", x=0.5, y=0.061)
    assert footprint_gap(b1, b2) == pytest.approx(0.001, abs=1e-4)
    # the duck's beak reaches 5 cm along its yaw, beyond its 3.5 cm body
    duck = ObjectSpec(name="d", kind="toy", shape="duck", x=0.5, y=0.0, yaw_deg=90.0)
    cup = ObjectSpec(name="c", x=0.5, y=0.085)
    assert footprint_gap(duck, cup) < 0.0 < footprint_gap(dataclass_replace(duck, yaw_deg=-90.0), cup)
    # a mug's handle on its +y side
    mug = ObjectSpec(name="m", x=0.5, y=0.0, handle=True)
    assert footprint_gap(mug, ObjectSpec(name="c", x=0.5, y=0.095)) < MIN_GAP_M
    assert footprint_gap(mug, ObjectSpec(name="c", x=0.5, y=-0.082)) >= MIN_GAP_M
    # the collision outline holds the visual one (a cup's collision shape reaches past its rim)
    for o in (a, mug, duck, ObjectSpec(name="l", lying=True, yaw_deg=33.0)):
        vis, col = object_footprint(o), object_footprint(o, collision=True)
        probe = ObjectSpec(name="p", kind="toy", shape="tower", x=o.x, y=o.y + 0.2)
        pf = object_footprint(probe)
        assert shapes.footprint_gap(col, pf) <= shapes.footprint_gap(vis, pf) + 1e-12


def dataclass_replace(o, **kw):
    import dataclasses
    return dataclasses.replace(o, **kw)


def test_the_loader_refuses_what_overlaps_only_by_its_real_outline():
    # lying-behind-standing's old circle test let a lying cup's corner 5 mm into a standing cup
    text = ("name: t\nobjects:\n  - {name: s, x: 0.5, y: 0.0}\n"
            "  - {name: l, x: 0.545, y: -0.03, lying: true, yaw_deg: 90}\n")
    with pytest.raises(Exception, match="overlaps"):
        parse_scenario(text, "t")
    ok = "name: t\nobjects:\n  - {name: s, x: 0.5, y: 0.0}\n  - {name: l, x: 0.5, y: 0.085, lying: true, yaw_deg: 90}\n"
    assert len(parse_scenario(ok, "t").objects) == 2


def test_dirt_boxes_cover_the_arc_and_the_band():
    boxes = shapes.dirt_boxes(100.0, 30.0, 0.01, 0.05)
    assert len(boxes) == 5
    yaws = [math.degrees(b["yaw"]) for b in boxes]
    assert yaws[0] == pytest.approx(30 - 40) and yaws[-1] == pytest.approx(30 + 40)
    for b in boxes:
        assert b["size"][2] == pytest.approx(0.04) and b["xyz"][2] == pytest.approx(0.03)
        r = math.hypot(b["xyz"][0], b["xyz"][1])
        assert shapes.cup_radius_at(0.03) < r < shapes.cup_radius_at(0.03) + 0.003
