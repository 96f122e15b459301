"""The station: one scenario's Drake diagram, simulator and context, reset per seed.

In Drake's hardware-station style, everything that changes while the world runs is in the
Context: the plant's state, the joint command source's command and memory
(scene/command.py), and a seed's randomised world as parameters (scene/diagram.py,
`apply_sample`: friction, mass, joint offsets, the camera's true pose, the lights; the arm's
PD gains, which pydrake lets one set on the model only, are set there at every reset).
So one station serves every episode of its scenario: `reset(seed)` restores the Context the
diagram was built with, applies the seed's draw (scene/variation.py), puts the arm home and
the objects where the seed drew them and lets them settle - the same world, bit for bit, as a
station built afresh and reset to that seed (tests/test_station.py).

The station is neither the robot nor the truth: `scene.robot.Robot` is what the robot senses
and commands through it, `scene.truth.Truth` what only the simulator knows.
"""

from __future__ import annotations

import math

import numpy as np

from scene.controllers import arm_position_indices
from scene.diagram import apply_sample, build_diagram, model_renderer, object_pose
from scene.layout import DIVERGE_V, HOME
from scene.scenario import Scenario, load_scenario
from scene.sensor import make_sensor
from scene.variation import sample_world

SETTLE_S = 0.25                      # simulated time the objects get to settle at start


def same_diagram(a: Scenario, b: Scenario) -> bool:
    """Whether scenarios `a` and `b` build the same diagram (scene/diagram.py): they differ at
    most in what only a reset reads - the camera model (`camera.noise`, `camera.kinect`:
    scene/sensor.py) and the variation ranges (scene/variation.py)."""
    import dataclasses

    return dataclasses.replace(b, camera=dataclasses.replace(b.camera, noise=a.camera.noise, kinect=a.camera.kinect),
                               variation=a.variation) == a


class Station:
    """The Drake world of `scenario` (a Scenario or a built-in name / file); `reset(seed)`
    before use (DrakeWorld does)."""

    def __init__(self, scenario: Scenario | str, meshcat=None):
        from pydrake.systems.analysis import Simulator

        self.scenario = load_scenario(scenario) if isinstance(scenario, str) else scenario
        self.meshcat = meshcat
        self.h = build_diagram(self.scenario, meshcat)
        self.plant = self.h.plant
        self.simulator = Simulator(self.h.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self._built = self.context.Clone()           # the nominal Context every reset starts from
        self._lit_by_default = None                  # the scene graph's, with the default-light engine
        self.arm_idx = arm_position_indices(self.plant, self.h.arm)
        self.label_to_object: dict[int, str] = {int(b.index()): n for n, b in self.h.bodies.items()}
        self.seed: int | None = None
        self.sample = None                           # scene.variation.WorldSample of the seed
        self.sensor = None                           # scene.sensor.KinectSensor, None: exact images

    @property
    def time(self) -> float:
        return self.context.get_time()

    def reset(self, seed: int, settle_s: float = SETTLE_S, scenario: Scenario | None = None) -> None:
        """The world of `seed`: the built Context restored, the seed's randomised world applied,
        the arm at home (plus the seed's joint offsets), the objects at their drawn poses,
        `settle_s` simulated seconds to settle; the robot log and a Meshcat recording start
        afresh. `scenario`: from now on the station's scenario seen through another camera
        model or varied by other ranges (`with_noise`, `with_variation`: the same diagram, so
        the world is the one a station built for `scenario` gives); ValueError for any other."""
        from pydrake.math import RigidTransform, RollPitchYaw

        if scenario is not None:
            if not same_diagram(self.scenario, scenario):
                raise ValueError(f"scenario {scenario.name!r} builds another diagram than {self.scenario.name!r}: "
                                 "only its camera model (camera.noise, camera.kinect) and variation may differ")
            self.scenario = scenario
        self.seed = int(seed)
        self.sample = sample_world(self.scenario, self.seed)
        self.sensor = make_sensor(self.scenario.camera, self.seed)
        ctx, plant, h = self.context, self.plant, self.h
        ctx.SetTimeStateAndParametersFrom(self._built)
        if not self.sample.lights:
            self._default_light(ctx)
        apply_sample(h, ctx, self.sample)
        command_ctx = h.command.GetMyMutableContextFromRoot(ctx)
        q = plant.GetPositions(self.plant_context, h.arm)
        q[:] = HOME + h.command.offset(command_ctx)   # the arm starts where its offset puts it
        plant.SetPositions(self.plant_context, h.arm, q)
        h.command.set_hold(command_ctx, HOME)
        for o in self.scenario.objects:
            X = object_pose(o)
            drawn = self.sample.object(o.name)
            dyaw = math.radians(drawn.dyaw_deg)
            X = RigidTransform(RollPitchYaw(0, 0, dyaw).ToRotationMatrix() @ X.rotation(),
                               X.translation() + np.array([drawn.dx, drawn.dy, 0.0]))
            plant.SetFreeBodyPose(self.plant_context, h.bodies[o.name], X)
        h.pose_logger.clear()
        if h.visualizer is not None:
            # Record the whole episode (for --html) and keep publishing the poses live, so the
            # live page shows the scene as it is and as it moves.
            h.visualizer.DeleteRecording()
            h.visualizer.StartRecording(set_transforms_while_recording=True)
        self.simulator.Initialize()
        if settle_s > 0:
            self.simulator.AdvanceTo(settle_s)

    def _default_light(self, ctx) -> None:
        """The scene graph's part of `ctx` (just restored) as a station whose model held the
        default-light render engine from the start would have it: the engine copied from the
        model into a Context, cloned, and restored into `ctx`. The same copies, since the
        engine's order of geometries (which decides the few pixels where two surfaces lie at
        one depth) changes as it is copied; lit worlds replace the engine (`apply_sample`)."""
        sg = self.h.scene_graph
        if self._lit_by_default is None:
            model_renderer(self.h)
            self._lit_by_default = sg.CreateDefaultContext().Clone()
        target = sg.GetMyMutableContextFromRoot(ctx)
        for i in range(target.num_abstract_parameters()):
            target.get_mutable_abstract_parameter(i).SetFrom(self._lit_by_default.get_abstract_parameter(i))

    # ---- the simulation -------------------------------------------------------------
    def advance_to(self, t: float) -> None:
        """Let simulated time pass to `t` (raises RuntimeError when the solver fails)."""
        self.simulator.AdvanceTo(t)

    def diverged(self) -> str | None:
        """Why the simulation stopped being physical (a generalized velocity not finite or above
        DIVERGE_V), or None: the simulator's own sanity check, not a sensor."""
        v = self.plant.GetVelocities(self.plant_context)
        if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > DIVERGE_V:
            return "velocities out of bounds"
        return None

    # ---- the camera -----------------------------------------------------------------
    def _camera_context(self):
        return self.h.camera.GetMyContextFromRoot(self.context)

    def camera_images(self, noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(rgb uint8 HxWx3, depth float32 HxW metres, inf where nothing returns) now, through
        the scenario's sensor model (`noise=False`: the renderer's exact images)."""
        cam, cc = self.h.camera, self._camera_context()
        rgb = np.array(cam.color_image_output_port().Eval(cc).data[:, :, :3], dtype=np.uint8)
        depth = np.array(cam.depth_image_32F_output_port().Eval(cc).data[:, :, 0], dtype=np.float32)
        depth[~np.isfinite(depth) | (depth <= 0)] = np.inf
        if noise and self.sensor is not None:
            rgb, depth = self.sensor.apply(rgb, depth, self.h.K, self.time)
        return rgb, depth

    def camera_rgb(self) -> np.ndarray:
        """The renderer's colour image now (uint8 HxWx3): no depth, no noise."""
        cam = self.h.camera
        return np.array(cam.color_image_output_port().Eval(self._camera_context()).data[:, :, :3], dtype=np.uint8)

    def label_image(self) -> np.ndarray:
        """The renderer's label image now (int32 HxW: body indices; `label_to_object`)."""
        cam = self.h.camera
        return np.array(cam.label_image_output_port().Eval(self._camera_context()).data[:, :, 0], dtype=np.int32)

    def publish_recording(self) -> None:
        """Stop recording and send the recorded animation to Meshcat."""
        if self.h.visualizer is not None:
            self.h.visualizer.StopRecording()
            self.h.visualizer.PublishRecording()
