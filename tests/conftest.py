import gc
import os
import sys
from pathlib import Path

# The planner's parallel kernel runs on numba's OpenMP threading layer (planning/kernel.py).
# GNU OpenMP's threads spin for a while after each parallel region, waiting for the next one;
# with the suite's workers (one more than the cores) and the processes they start sharing the
# cores, that spinning took CPU from the tests themselves: the planner's test files took about
# twice the CPU (tests/test_pgi.py: 25 s, 9 s passive). Passive threads sleep at once; the
# results are the same bits (only how an idle thread waits changes). Set before any kernel
# runs (libgomp reads it when it loads), and inherited by the `dishbot` processes, consoles
# and Dask workers the tests start; a value already in the environment is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


import pytest


@pytest.fixture(scope="session", autouse=True)
def _compiled_planner_kernel():
    """Compile the planner's numba kernel once (or load its cache, about a second) before the
    tests, so that tests running `dishbot` in a fresh process with a timeout do not pay the
    compilation (minutes on a busy machine after planning/kernel.py changed)."""
    from planning import pomdp_planner
    from scene.perception import kernels

    pomdp_planner.warm()
    kernels.load()      # perception's compiled loops likewise (scene/perception/kernels.py)
    # Everything alive now (the test modules, dishbot's, numba's, Drake's, ...) lives for the
    # whole session: out of the garbage collector's sight, each full collection in the tests
    # looks at the tests' objects only (they took a quarter of the CPU of Textual's tests).
    # Reference counting frees as before and the cycles the tests make are still collected;
    # only a cycle of these frozen objects, were one to become garbage, would stay to the end.
    gc.collect()
    gc.freeze()


@pytest.fixture(scope="session")
def chromium():
    """Debian's chromium for browser tests (tests/browser.py): installed when missing and we
    are root; the test is skipped with the reason otherwise."""
    from tests.browser import Unavailable, find_chromium

    try:
        return find_chromium()
    except Unavailable as exc:
        pytest.skip(f"no headless browser: {exc}")


@pytest.fixture(scope="session")
def drake_world():
    """One Drake world per scenario for the session's tests (a station, scene/station.py):
    `drake_world(scenario, seed)` is that world reset to `seed` - bit for bit a world built
    afresh (tests/test_station.py) - without building the diagram again. The last few
    scenarios' worlds are kept."""
    from collections import OrderedDict

    from scene.world import DrakeWorld

    worlds: OrderedDict = OrderedDict()

    def get(scenario, seed: int = 0):
        key = scenario if isinstance(scenario, str) else repr(scenario)
        w = worlds.pop(key, None)
        if w is None:
            w = DrakeWorld(scenario, seed)
        else:
            w.reset(seed)
        worlds[key] = w
        while len(worlds) > 3:
            worlds.popitem(last=False)
        return w

    return get


def pytest_collection_modifyitems(config, items):
    """The files with slow tests (Drake end to end, browsers, subprocesses) first: pytest-xdist
    hands whole files to its workers in this order (./test.sh: --dist loadfile), so the long
    files start at once and the many short ones fill the workers' last minutes evenly, rather
    than one worker finishing a long file alone at the end. Each file keeps its own order."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)
