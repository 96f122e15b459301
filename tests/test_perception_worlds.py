"""The ten simulation configurations captured by perception (planning/worlds/sim-N.json).
(That `dishbot capture --all` would write the same files: tests/test_perception_drake.py.)"""

import pytest

from planning.world import load_world

SIMS = [f"sim-{i}" for i in range(1, 11)]


@pytest.mark.parametrize("name", SIMS)
def test_captured_configuration_loads_with_eight_cups_on_the_table(name):
    w = load_world(name)
    assert len(w.objects) == 8 and all(o.on_table for o in w.objects)
    assert w.ids == [f"obj{i}" for i in range(1, 9)]
    assert any(o.occluders for o in w.objects)            # clutter: some occlusion
    assert all(o.memory for o in w.objects)                # every cup was observed once
    seen = [o.memory[0].observed for o in w.objects]
    assert 1 <= seen.count("dirty") <= 4                   # 4 dirty cups, some dirt hidden
