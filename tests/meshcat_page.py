"""Reading a Meshcat page in the test browser: is Drake's world drawn where it is?

`MeshcatPage(browser)` waits until the scene's meshes have arrived, reads the page's camera
(pose and intrinsics, in Drake's world frame), hides Drake's objects (client side only) and
seeks a recorded animation. `expected(world, camera)` renders, with Drake's own renderer,
a label image of the same view at the world's current state: which pixels show the arm and
each object. `check_drawn(...)` compares that with the pixels that change when the page hides
them (a screenshot with and one without): each must be drawn where Drake says it is.
"""

from __future__ import annotations

import json
import time

import numpy as np

MESH_COUNT = "(() => { let n = 0; viewer.scene.traverse(o => { if (o.isMesh) n++; }); return n; })()"
NEXT_FRAMES = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))"
ARM_MODEL = "j2n6s300"
DIFF_LEVEL = 12                                        # summed RGB change that counts as "drawn here" (unchanged pixels: 0)


MIN_PIXELS = 30        # an object Drake's render shows by fewer pixels is not a fair test
MIN_SHOWN = 0.85       # of the pixels where Drake has an object, at least this share must be drawn
SLACK_PX = 3           # silhouettes may differ by this much (meshes, antialiasing)
MAX_STRAY = 0.03       # at most this share of the drawn pixels may lie elsewhere


def _matrix(elements) -> np.ndarray:
    return np.array(elements, float).reshape(4, 4).T     # three.js stores column-major


class MeshcatPage:
    def __init__(self, browser, min_meshes: int = 20, timeout_s: float = 90.0) -> None:
        self.b = browser
        self.min_meshes, self.timeout_s = min_meshes, timeout_s
        self.reloads = 0
        self._load()

    def _load(self) -> None:
        self.b.wait_for(f"typeof viewer !== 'undefined' && {MESH_COUNT} >= {self.min_meshes}", self.timeout_s)
        self.settle(self.timeout_s)
        self.b.evaluate("window.dishbotLoaded = true")

    def ensure_loaded(self) -> None:
        """A live page reloads itself when its websocket reconnects (Meshcat's page does that,
        e.g. after the server dropped a client that fell behind): wait for the new page."""
        try:
            loaded = self.b.evaluate("window.dishbotLoaded === true")
        except RuntimeError:  # navigating
            loaded = False
        if not loaded:
            self.reloads += 1
            self._load()

    def settle(self, timeout_s: float = 90.0, quiet_s: float = 1.0) -> None:
        """Wait until the scene stops changing (meshes and camera the same for `quiet_s`): the
        server sends the scene, then the camera pose, as separate messages."""
        js = f"JSON.stringify([{MESH_COUNT}, viewer.camera.matrixWorld.elements, viewer.camera.projectionMatrix.elements])"
        deadline = time.monotonic() + timeout_s
        last, since = None, time.monotonic()
        while True:
            now = self.b.evaluate(js)
            if now != last:
                last, since = now, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"the Meshcat page kept changing for {timeout_s:.0f} s")
            time.sleep(0.2)

    def drake_paths(self) -> list[str]:
        return self.b.evaluate("Object.keys(viewer.scene_tree.find(['drake', 'visualizer']).children)")

    def camera(self) -> dict:
        """The page's camera: X_WC (4x4, Drake's world frame and camera convention: x right,
        y down, z forward), focal lengths and size in pixels."""
        m = self.b.evaluate("""(() => {
            viewer.camera.updateMatrixWorld(true);
            const d = viewer.scene_tree.find(['drake', 'visualizer']).object;
            d.updateMatrixWorld(true);
            const c = viewer.renderer.domElement;
            return {P: viewer.camera.projectionMatrix.elements, C: viewer.camera.matrixWorld.elements,
                    D: d.matrixWorld.elements, w: c.clientWidth, h: c.clientHeight};
        })()""")
        P = _matrix(m["P"])
        # three.js camera: looks along -z with y up; Drake's: z forward, y down.
        X_WC = np.linalg.inv(_matrix(m["D"])) @ _matrix(m["C"]) @ np.diag([1.0, -1.0, -1.0, 1.0])
        w, h = int(m["w"]), int(m["h"])
        return {"X_WC": X_WC, "fx": P[0, 0] * w / 2, "fy": P[1, 1] * h / 2, "width": w, "height": h}

    def set_visible(self, models, visible: bool) -> None:
        self.b.evaluate(f"""(async () => {{
            for (const n of {json.dumps(list(models))})
                viewer.scene_tree.find(['drake', 'visualizer', n]).object.visible = {str(visible).lower()};
            viewer.set_dirty();
            return await {NEXT_FRAMES};
        }})()""")

    def seek(self, t: float) -> None:
        """Show the recorded animation at time `t` (s; the recording starts at simulated 0)."""
        self.b.evaluate(f"""(async () => {{
            viewer.animator.pause(); viewer.animator.seek({float(t)});
            return await {NEXT_FRAMES};
        }})()""")

    def wait_until_at(self, positions: dict, tol_m: float = 0.002, timeout_s: float = 60.0) -> None:
        """Wait until the page has every body at its position ({"model/body": xyz}, Drake's
        world frame): a live page shows the stream's latest poses a moment after they are sent."""
        want = json.dumps({k: [float(x) for x in v] for k, v in positions.items()})
        js = f"""(() => {{
            const off = [];
            for (const [path, p] of Object.entries({want})) {{
                const o = viewer.scene_tree.find(['drake', 'visualizer', ...path.split('/')]).object;
                const d = Math.hypot(o.position.x - p[0], o.position.y - p[1], o.position.z - p[2]);
                if (d > {tol_m}) off.push(path + ' ' + (100 * d).toFixed(1) + ' cm off');
            }}
            return off;
        }})()"""
        self.ensure_loaded()
        deadline = time.monotonic() + timeout_s
        while off := self.b.evaluate(js):
            if time.monotonic() > deadline:
                raise TimeoutError(f"after {timeout_s:.0f} s the page still has " + ", ".join(off[:4]))
            time.sleep(0.25)

    def duration(self) -> float:
        return float(self.b.evaluate("viewer.animator.duration"))

    def shots(self, models, png_prefix=None):
        """(screenshot with everything, screenshot with `models` hidden), both taken with the
        same camera (RuntimeError if it moved)."""
        self.ensure_loaded()
        camera = self.camera()
        full = self.b.screenshot(None if png_prefix is None else f"{png_prefix}.png")
        self.set_visible(models, False)
        bare = self.b.screenshot(None if png_prefix is None else f"{png_prefix}-bare.png")
        self.set_visible(models, True)
        if not np.allclose(self.camera()["X_WC"], camera["X_WC"]):
            raise RuntimeError("the page's camera moved during the screenshots")
        return full, bare


def expected(world, camera: dict) -> dict:
    """Drake's label render of the page's view at the world's state now: model instance
    name -> boolean mask of the pixels that show it (nearer surfaces hide farther ones),
    the simulated time, and where the objects' and the arm's bodies are ("model/body" -> xyz)."""
    from pydrake.geometry import ClippingRange, ColorRenderCamera, RenderCameraCore
    from pydrake.math import RigidTransform
    from pydrake.multibody.tree import BodyIndex
    from pydrake.systems.sensors import CameraInfo

    from scene.diagram import RENDERER

    w, h = camera["width"], camera["height"]
    info = CameraInfo(w, h, camera["fx"], camera["fy"], w / 2 - 0.5, h / 2 - 0.5)
    cam = ColorRenderCamera(RenderCameraCore(RENDERER, info, ClippingRange(0.01, 20.0), RigidTransform()), False)
    sg = world.h.scene_graph
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(world.context))
    label = np.array(query.RenderLabelImage(cam, sg.world_frame_id(), RigidTransform(camera["X_WC"])).data[:, :, 0])
    plant = world.plant
    masks = {}
    for value in np.unique(label):
        if 0 <= value < plant.num_bodies():
            model = plant.GetModelInstanceName(plant.get_body(BodyIndex(int(value))).model_instance())
            masks[model] = masks.get(model, np.zeros(label.shape, bool)) | (label == value)
    positions = {}
    for model in list(world.h.objects) + [ARM_MODEL]:
        mi = plant.GetModelInstanceByName(model)
        for bi in plant.GetBodyIndices(mi):
            body = plant.get_body(bi)
            if not plant.GetVisualGeometriesForBody(body):
                continue  # no node on the page (e.g. the end-effector frame's body)
            positions[f"{model}/{body.name()}"] = plant.EvalBodyPoseInWorld(world.plant_context, body).translation()
    return {"time": world.time, "masks": masks, "positions": positions}


def check_drawn(full: np.ndarray, bare: np.ndarray, expect: dict, models) -> list[str]:
    """Problems (empty = the page draws each of `models` where Drake's render has it)."""
    import cv2

    drawn = np.abs(full.astype(int) - bare.astype(int)).sum(axis=2) > DIFF_LEVEL
    near = lambda m: cv2.dilate(m.astype(np.uint8), np.ones((2 * SLACK_PX + 1,) * 2, np.uint8)) > 0
    problems = []
    union = np.zeros(drawn.shape, bool)
    for model in models:
        mask = expect["masks"].get(model)
        if mask is None or mask.sum() < MIN_PIXELS:
            problems.append(f"{model}: Drake's render of this view does not show it (test set-up)")
            continue
        union |= mask
        shown = drawn[mask].mean()
        if shown < MIN_SHOWN:
            ys, xs = np.nonzero(mask)
            problems.append(f"{model}: only {shown:.0%} of the {mask.sum()} pixels where Drake has it "
                            f"(around pixel {int(xs.mean())}, {int(ys.mean())}) are drawn")
    stray = drawn & ~near(union)
    if stray.sum() > MAX_STRAY * max(drawn.sum(), 1):
        ys, xs = np.nonzero(stray)
        problems.append(f"{stray.sum()} of {drawn.sum()} drawn pixels lie where Drake has none of "
                        f"{', '.join(models)} (around pixel {int(xs.mean())}, {int(ys.mean())})")
    return problems
