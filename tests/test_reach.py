"""The measured reach map (scene/reach.py): shipped data that fresh IK reproduces, conservative
lookups, and the scenario loader refusing what no candidate can grasp."""

import numpy as np
import pytest

from scene.reach import ReachMap, shipped_map
from scene.scenario import ScenarioError, builtin_names, load_scenario, parse_scenario


def test_shipped_map_covers_the_placement_box_and_ends_before_the_table_does():
    m = shipped_map()
    assert m.tilts_deg == (0.0, 15.0, 30.0) and m.min_tilt.shape == (len(m.zs), len(m.ys), len(m.xs))
    for x in np.linspace(0.32, 0.70, 5):                 # standing-cup targets across the box
        for y in np.linspace(-0.23, 0.23, 5):
            assert m.reachable(x, y, 0.075), (x, y)
    lo, hi = m.radial_bounds(0.6, 0.0, 0.075)
    assert 0.2 < lo < 0.3 and 0.76 < hi < 0.84           # about 0.25 .. 0.80 m from the base
    assert not m.reachable(0.86, 0.0, 0.075)              # off the far end
    # a vertical hand stops near 0.68 m (issue 11's measurement); tilts carry on
    assert m.min_tilt_at(0.60, 0.0, 0.075) == 0.0 and m.min_tilt_at(0.74, 0.0, 0.075) > 0.0


def test_lookups_are_conservative():
    # bits: 1 = vertical, 2 = 15 deg, 4 = 30 deg; rows are y, columns x
    bits = np.array([[[7, 3, 6], [1, 0, 4], [1, 1, 1]]], dtype=np.int16)
    m = ReachMap([0.0, 0.1, 0.2], [0.0, 0.1, 0.2], [0.05], (0.0, 15.0, 30.0), bits)
    assert m.min_tilt.tolist() == [[[0, 0, 1], [0, -1, 2], [0, 0, 0]]]
    assert m.min_tilt_at(0.0, 0.0, 0.05) == 0.0                 # a node
    assert m.min_tilt_at(0.05, 0.05, 0.05) is None              # a cell with an unreachable corner
    assert m.min_tilt_at(0.15, 0.01, 0.05) is None
    assert m.min_tilt_at(0.15, 0.0, 0.05) == 15.0               # one tilt must reach the whole cell
    assert m.min_tilt_at(0.3, 0.0, 0.05) is None                # off the grid
    assert m.tilt_fails_around(0.05, 0.15, 0.05, 15.0) and not m.tilt_fails_around(0.05, 0.05, 0.05, 15.0)
    assert not m.tilt_fails_around(0.5, 0.5, 0.05, 30.0)        # off the grid: try it


@pytest.mark.parametrize("k", range(6))
def test_shipped_nodes_match_fresh_ik(k):
    """Spot checks: nodes where the reach changes (the map's edges) and inside, at every
    height, recomputed with the robot's own IK chain (every tilt)."""
    pytest.importorskip("pydrake")
    from scene.grasping import TILTS_DEG
    from scene.grasping import standard_planner
    from scene.layout import CAMERA_POSITION
    from scene.reach import node_bits

    m = shipped_map()
    edge = np.argwhere(np.diff(m.bits, axis=2) != 0)
    rng = np.random.default_rng(11)
    iz, iy, ix = edge[rng.integers(len(edge), size=6)[k]] if k < 4 else \
        (k - 4, rng.integers(8, 30), rng.integers(5, 25))
    planner = _PLANNER.setdefault("p", standard_planner(CAMERA_POSITION[:2], reach_map=None))
    x, y, z = float(m.xs[ix]), float(m.ys[iy]), float(m.zs[iz])
    fresh, shipped = node_bits(planner, x, y, z, TILTS_DEG), int(m.bits[iz, iy, ix])
    if "unmeasured" in m.meta:      # measured up to each node's least reaching tilt only
        assert (fresh & -fresh) == (shipped & -shipped) and fresh & ~shipped == 0, (x, y, z, fresh, shipped)
    else:
        assert fresh == shipped, (x, y, z)


_PLANNER: dict = {}


def test_loader_refuses_out_of_reach_unless_marked():
    text = ("name: far\nobjects:\n  - {name: ok, kind: cup, x: 0.5, y: 0.0}\n"
            "  - {name: beyond, kind: cup, x: 0.72, y: 0.16, lying: true, yaw_deg: 0}\n")
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "far.yaml")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("far.yaml: objects[1]: 'beyond' at (0.720, 0.160)")
    assert "out of the arm's reach" in msg and "grasps from r = " in msg and "reachable: false" in msg
    sc = parse_scenario(text.replace("yaw_deg: 0}", "yaw_deg: 0, reachable: false}"), "far.yaml")
    assert not sc.object("beyond").reachable and sc.object("ok").reachable
    with pytest.raises(ScenarioError, match=r"objects\[1\]\.reachable: expected true or false"):
        parse_scenario(text.replace("yaw_deg: 0}", "yaw_deg: 0, reachable: 3}"), "far.yaml")
    # out of reach on purpose may stand beyond the placement box's far edge, not beyond the view
    far = "name: far\nobjects:\n  - {name: beyond, kind: cup, x: 0.79, y: 0.16%s}\n"
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.x: 0.79 is outside the workspace"):
        parse_scenario(far % "", "far.yaml")
    assert not parse_scenario(far % ", reachable: false", "far.yaml").object("beyond").reachable
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.x: 0.85 is outside .*for `reachable: false`"):
        parse_scenario((far % ", reachable: false").replace("0.79", "0.85"), "far.yaml")


def test_every_builtin_scenario_loads():
    for name in builtin_names():
        load_scenario(name)
