import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


import pytest


@pytest.fixture(scope="session", autouse=True)
def _compiled_planner_kernel():
    """Compile the planner's numba kernel once (or load its cache, about a second) before the
    tests, so that tests running `dishbot` in a fresh process with a timeout do not pay the
    compilation (minutes on a busy machine after planning/kernel.py changed)."""
    from planning import kernel
    from scene.perception import kernels

    kernel.warm()
    kernels.load()      # perception's compiled loops likewise (scene/perception/kernels.py)


@pytest.fixture(scope="session")
def chromium():
    """Debian's chromium for browser tests (tests/browser.py): installed when missing and we
    are root; the test is skipped with the reason otherwise."""
    from tests.browser import Unavailable, find_chromium

    try:
        return find_chromium()
    except Unavailable as exc:
        pytest.skip(f"no headless browser: {exc}")
