"""Meshcat in a real browser (headless chromium, tests/browser.py): the live page during a
run and the standalone recording both show the arm and the cups where the simulation has
them - at the start, while a LIFT holds a cup up, and after a WASH put the other cup in the
dishwasher."""

from __future__ import annotations

import numpy as np
import pytest

from tests.browser import Browser
from tests.meshcat_page import ARM_MODEL, MeshcatPage, check_drawn, expected

pytestmark = pytest.mark.slow

SCENE = "dirty-behind-clean"     # front (clean) hides back (dirty)


@pytest.fixture(scope="module")
def run(chromium, tmp_path_factory):
    """A LIFT of the front cup and a WASH of the back cup with live Meshcat, the browser on
    the live page throughout; then the recording saved as HTML. Collects the screenshots'
    problems (tests assert) and what Drake rendered of the same view."""
    from scene.meshcat_server import save_html, start_meshcat
    from scene.world import DrakeWorld

    out = tmp_path_factory.mktemp("meshcat")
    meshcat = start_meshcat("localhost", 0)
    world = DrakeWorld(SCENE, seed=0, meshcat=meshcat)
    models = list(world.h.bodies) + [ARM_MODEL]
    result = {"live": {}, "expected": {}, "models": models, "out": out}
    with Browser(chromium) as b:
        b.open(meshcat.web_url())
        page = MeshcatPage(b)
        camera = result["camera"] = page.camera()

        def look(name):
            expect = result["expected"][name] = expected(world, camera)
            page.wait_until_at(expect["positions"])
            full, bare = page.shots(models, out / f"live-{name}")
            result["live"][name] = check_drawn(full, bare, expect, models)

        look("start")
        lift = world.execute("LIFT", world.object_centroid("front"), observe=lambda frame: look("held"))
        wash = world.execute("WASH", world.object_centroid("back"))
        look("end")
        result["reloads"] = page.reloads
    result["outcomes"] = (lift.reason, wash.reason)
    result["locations"] = {t.name: t.location for t in world.ground_truth()}
    world.publish_recording()
    result["html"] = out / "episode.html"
    result["html_bytes"] = save_html(meshcat, str(result["html"]))
    result["end_time"] = world.time
    return result


def test_live_page_shows_the_scene_as_it_moves(run):
    assert run["outcomes"] == ("lifted and put back", "in the dishwasher")
    assert run["locations"] == {"front": "table", "back": "dishwasher"}
    assert set(run["live"]) == {"start", "held", "end"}
    for name, problems in run["live"].items():
        assert not problems, f"live page at {name}: " + "; ".join(problems)
    # The views differ where things moved: the held cup was drawn off its place, and the
    # washed cup left the table.
    ex = run["expected"]
    for name, model in (("held", "front"), ("end", "back")):
        moved = ex[name]["masks"][model] & ~ex["start"]["masks"][model]
        assert moved.sum() > 0.5 * ex[name]["masks"][model].sum()


def test_recording_holds_the_whole_run(run, chromium):
    with Browser(chromium) as b:
        b.record_requests()
        b.open(run["html"].as_uri())
        page = MeshcatPage(b)
        # Standalone: everything the page loaded came from the file itself.
        assert all(u.startswith(("file:", "data:")) for u in b.requested_urls()), b.requested_urls()
        assert page.duration() == pytest.approx(run["end_time"], abs=0.1)
        assert np.allclose(page.camera()["X_WC"], run["camera"]["X_WC"], atol=1e-6)  # the same view
        for name in ("start", "held", "end"):
            expect = run["expected"][name]
            page.seek(expect["time"])
            page.wait_until_at(expect["positions"], tol_m=0.005)  # frames are 1/30 s apart
            full, bare = page.shots(run["models"], run["out"] / f"html-{name}")
            problems = check_drawn(full, bare, expect, run["models"])
            assert not problems, f"recording at t={expect['time']:.2f} s ({name}): " + "; ".join(problems)
