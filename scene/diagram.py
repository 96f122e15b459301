"""`build_diagram` builds the Drake diagram of a scenario; `apply_sample` puts a seed's
randomised world into a Context of it (scene/variation.py: friction, mass, joint offsets, the
camera's true pose and the lights are parameters of the Context, the arm's PD gains are set on
the model; so one diagram serves every seed: scene/station.py).

Choices (the issue leaves them to us):
- Contact: point contact with the SAP solver and `sap_near_rigid_threshold = 0`, step
  `scenario.time_step` (5 ms by default). Hydroelastic contact was ~15x slower here; SAP with
  point contact is stable at 5 ms for PD-controlled joints (implicit PD in the solver), and
  the zero near-rigid threshold keeps the 10 g finger links from sinking into cups.
- Control: every arm and finger joint has an actuator with PD gains (`PdControllerGains`),
  driven through the plant's desired-state input by a `JointCommandSource` whose trajectory
  the controllers replace between simulation segments, plus a gravity feedforward on the
  actuation input (without it the PD arm sagged about 1 cm at the hand). No
  inverse-dynamics controller: implicit PD in SAP is stable at 5 ms, explicit control
  needed 1 ms steps here.
- Camera: `RgbdSensor` on a VTK render engine (headless), color + depth + label.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import xml.etree.ElementTree as ET

import numpy as np

from scene.camera import camera_pose, intrinsics
from scene.command import make_command_source
from scene.layout import ARM_JOINTS, DISHWASHER_XY, FINGER_JOINTS, HOME_Q, MODELS, PACKAGE, TABLE_CENTRE
from scene.meshcat_server import set_default_view
from scene.pose_log import add_pose_logger
from scene.scenario import CUP_HEIGHT, CUP_RADIUS, DEFAULT_MASS, Scenario, dirt_patch_default
from scene.shapes import dirt_boxes, rest_pose

# PD gains per joint (kp N m/rad, kd N m s/rad). Stiff arm (tracking within ~1 mrad), soft
# fingers whose closed target lies past the object so their torque saturates at the cap.
ARM_GAINS = {"j1": (800, 40), "j2": (1500, 60), "j3": (1000, 40),
             "j4": (200, 5), "j5": (200, 5), "j6": (200, 5)}
FINGER_GAINS = (1.0, 0.02)
# N m caps: the two fingers push the object against the opposing thumb at about 40 degrees
# either side, so the thumb needs ~1.5x their torque for the squeeze to balance (the real
# fingers are non-backdrivable worm drives; PD fingers with equal caps push the object out
# towards the thumb). Overrides the URDF's 0.3 N m.
FINGER_EFFORT = {"finger_1": 0.9, "finger_2": 0.6, "finger_3": 0.6}

RENDERER = "dishbot_vtk"
DIRT_DIFFUSE = "0.118 0.667 0.157 1"      # the patch's green (models/objects/cup.sdf's dirt_*)


@dataclasses.dataclass
class Handles:
    """What the world needs to reach inside the built diagram."""

    diagram: object
    plant: object
    scene_graph: object
    arm: object                     # ModelInstanceIndex of the Jaco
    objects: dict                   # scenario object name -> ModelInstanceIndex
    bodies: dict                    # scenario object name -> Body
    command: object                 # JointCommandSource
    camera: object                  # RgbdSensor
    visualizer: object | None
    pose_logger: object             # scene.pose_log's sampler (the robot log's poses and joints)
    X_WC: np.ndarray                # camera pose (4x4): the nominal one the robot believes in
    K: np.ndarray                   # intrinsics (3x3)
    scenario: object = None         # the Scenario it was built from


def _inertial(o, mass: float | None = None):
    """(mass, {ixx, iyy, izz}) of a scenario object as its SDFormat text states them (6
    significant digits): the scenario's mass (or the kind's default) unless `mass` is given."""
    if o.kind == "cup":
        if mass is None:
            mass = o.mass if o.mass is not None else DEFAULT_MASS["cup"]
        r, h = CUP_RADIUS, CUP_HEIGHT
        inertia = {"ixx": mass * (3 * r * r + h * h) / 12, "iyy": mass * (3 * r * r + h * h) / 12,
                   "izz": mass * r * r / 2}
    else:
        link = _model_tree(o).getroot().find("model/link")
        if mass is None:
            mass = o.mass if o.mass is not None else DEFAULT_MASS[o.shape]
        base = float(link.find("inertial/mass").text)
        inertia = {k: float(link.find(f"inertial/inertia/{k}").text) * mass / base
                   for k in ("ixx", "iyy", "izz")}
    return float(f"{mass:.6g}"), {k: float(f"{v:.6g}") for k, v in inertia.items()}


@functools.lru_cache(maxsize=None)
def _model_text(name: str) -> str:
    """The text of models/objects/`name`. The fixed models are parsed from their text, as the
    objects are: pydrake's parser takes about 40 ms for an SDFormat *file* (its file path, on
    every call) but a few ms for the same text (a tenth of building a world; neither model
    refers to other files)."""
    return (MODELS / "objects" / name).read_text()


def _model_tree(o):
    """The object's model file, parsed (cups: models/objects/cup.sdf, toys: toy_SHAPE.sdf)."""
    return ET.parse(MODELS / "objects" / ("cup.sdf" if o.kind == "cup" else f"toy_{o.shape}.sdf"))


def _object_sdf(o) -> str:
    """The SDFormat text of one scenario object with the scenario's friction and mass (a
    randomised world's draws replace them in the Context: `apply_sample`)."""
    tree = _model_tree(o)
    link = tree.getroot().find("model/link")
    if o.kind == "cup":
        own_patch = dirt_patch_default(o)
        for el in list(link):
            name = el.get("name", "")
            if ((name.startswith("dirt_") and not (o.dirty and own_patch)) or (name.startswith("straw_") and not o.straws)
                    or (name.startswith("handle_") and not o.handle)):
                link.remove(el)
        if o.dirty and not own_patch:       # the scenario's patch instead of the file's
            first = next(i for i, el in enumerate(link) if el.tag == "collision")
            for k, b in enumerate(dirt_boxes(o.dirt_arc_deg, o.dirt_azimuth_deg, o.dirt_bottom, o.dirt_top)):
                v = ET.Element("visual", name=f"dirt_{k}")
                ET.SubElement(v, "pose").text = "{:.6f} {:.6f} {:.6f} 0 {:.6f} {:.6f}".format(*b["xyz"], b["pitch"], b["yaw"])
                ET.SubElement(ET.SubElement(ET.SubElement(v, "geometry"), "box"), "size").text = \
                    "{:.6f} {:.6f} {:.6f}".format(*b["size"])
                ET.SubElement(ET.SubElement(v, "material"), "diffuse").text = DIRT_DIFFUSE
                link.insert(first + k, v)
    mass, inertia = _inertial(o)
    tree.getroot().find("model").set("name", o.name)
    link.find("inertial/mass").text = f"{mass:.6g}"
    for k, v in inertia.items():
        link.find(f"inertial/inertia/{k}").text = f"{v:.6g}"
    for mu in link.iter("mu"):
        mu.text = f"{o.friction:.6g}"
    for mu in link.iter("mu2"):
        mu.text = f"{o.friction:.6g}"
    return ET.tostring(tree.getroot(), encoding="unicode")


def object_pose(o):
    """The initial pose X_WO of a scenario object resting on the table (scene/shapes.py
    `rest_pose`: a lying cup on its wall, the lowest line of its frustum flat)."""
    from pydrake.math import RigidTransform

    return RigidTransform(rest_pose(o.x, o.y, o.yaw_deg, lying=o.kind == "cup" and o.lying))


def _make_gravity_feedforward():
    from pydrake.systems.framework import BasicVector, LeafSystem

    class GravityFeedforward(LeafSystem):
        """Actuation feedforward that cancels gravity on the arm's own links, evaluated at the
        measured arm configuration (the PD gains then only correct tracking errors; without it
        the arm sagged about 1 cm at the hand)."""

        def __init__(self, plant, arm):
            super().__init__()
            self._plant = plant
            self._arm = arm
            self._ctx = plant.CreateDefaultContext()
            self._n = plant.num_positions(arm)
            self._nv = plant.num_velocities(arm)
            # Actuator order -> the arm's velocity index of each actuated joint.
            idx = []
            for a in plant.GetJointActuatorIndices(arm):
                j = plant.get_joint_actuator(a).joint()
                idx.append(j.velocity_start())
            arm_v0 = min(plant.get_joint(ji).velocity_start() for ji in plant.GetJointIndices(arm)
                         if plant.get_joint(ji).num_velocities() > 0)
            self._vidx = np.array(idx)
            self._arm_v0 = arm_v0
            self.DeclareVectorInputPort("arm_state", BasicVector(self._n + self._nv))
            self.DeclareVectorOutputPort("actuation", BasicVector(len(idx)), self._calc)

        def _calc(self, context, output):
            x = self.get_input_port().Eval(context)
            self._plant.SetPositions(self._ctx, self._arm, x[: self._n])
            tau_g = self._plant.CalcGravityGeneralizedForces(self._ctx)
            output.SetFromVector(-tau_g[self._vidx])

    return GravityFeedforward


def build_diagram(scenario: Scenario, meshcat=None) -> Handles:
    """Build the diagram of `scenario`: plant + scene graph, the welded table, dishwasher and
    arm, the free objects in their initial poses, the PD-actuated joints and their command
    source, the RGB-D camera, and Meshcat visualisation when `meshcat` is given. Its default
    Context has the scenario's nominal values and no render engine (`model_renderer` adds the
    default-light one); `apply_sample` puts a randomised world's draw into a Context, the
    engine with the draw's lights included."""
    from pydrake.geometry import (ClippingRange, ColorRenderCamera, CollisionFilterDeclaration, DepthRange,
                                  DepthRenderCamera, GeometrySet, MeshcatVisualizer, MeshcatVisualizerParams,
                                  RenderCameraCore, Role)
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import PdControllerGains
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.sensors import CameraInfo, RgbdSensor

    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=scenario.time_step, discrete_contact_approximation="sap",
                                  contact_model="point", sap_near_rigid_threshold=0.0)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))

    (table,) = parser.AddModelsFromString(_model_text("table.sdf"), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table),
                     RigidTransform([TABLE_CENTRE[0], TABLE_CENTRE[1], 0.0]))
    (dish,) = parser.AddModelsFromString(_model_text("dishwasher.sdf"), "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("dishwasher", dish),
                     RigidTransform([DISHWASHER_XY[0], DISHWASHER_XY[1], 0.0]))
    (arm,) = parser.AddModels(url=f"package://{PACKAGE}/jaco/j2n6s300.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", arm), RigidTransform())

    objects, bodies = {}, {}
    for o in scenario.objects:
        (mi,) = parser.AddModelsFromString(_object_sdf(o), "sdf")
        objects[o.name] = mi
        body = plant.GetBodyByName("cup" if o.kind == "cup" else o.shape, mi)
        bodies[o.name] = body
        plant.SetDefaultFloatingBaseBodyPose(body, object_pose(o))

    for name in ARM_JOINTS + FINGER_JOINTS:
        act = plant.GetJointActuatorByName(f"{name}_motor", arm)
        kp, kd = ARM_GAINS[name] if name in ARM_GAINS else FINGER_GAINS
        act.set_controller_gains(PdControllerGains(p=kp, d=kd))
        if name in FINGER_JOINTS:
            act.set_effort_limit(FINGER_EFFORT[name])
        # Rotor inertia keeps the light wrist and finger links well conditioned.
        act.set_default_rotor_inertia(1e-4 if name in FINGER_JOINTS else 0.01)
        act.set_default_gear_ratio(1.0)
    plant.Finalize()

    # Collisions: the arm never collides with itself or with the table under its base.
    def geoms(instance, body_names=None):
        ids = []
        for bi in plant.GetBodyIndices(instance):
            b = plant.get_body(bi)
            if body_names is None or b.name() in body_names:
                ids += plant.GetCollisionGeometriesForBody(b)
        return ids
    arm_ids = geoms(arm)
    cfm = scene_graph.collision_filter_manager()
    cfm.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(arm_ids)))
    cfm.Apply(CollisionFilterDeclaration().ExcludeBetween(
        GeometrySet(geoms(arm, {"base", "link_1", "link_2"})), GeometrySet(geoms(table) + geoms(dish))))

    # Joint command source -> desired state input (actuator order = URDF transmission order).
    n_act = plant.num_actuated_dofs(arm)
    q0 = np.concatenate([HOME_Q, np.zeros(3)])
    command = builder.AddSystem(make_command_source(n_act, q0))
    command.set_name("joint_command")
    builder.Connect(command.get_output_port(), plant.get_desired_state_input_port(arm))

    gravity = builder.AddSystem(_make_gravity_feedforward()(plant, arm))
    gravity.set_name("gravity_feedforward")
    builder.Connect(plant.get_state_output_port(arm), gravity.get_input_port())
    builder.Connect(gravity.get_output_port(), plant.get_actuation_input_port(arm))

    # Camera.
    # No render engine in the model yet: a randomised world's is its lights' (`apply_sample`),
    # the default-light one is added on first need (`model_renderer`).
    cam = scenario.camera
    info = CameraInfo(cam.width, cam.height, math.radians(cam.fov_y_deg))
    core = RenderCameraCore(RENDERER, info, ClippingRange(cam.near, cam.far), RigidTransform())
    color = ColorRenderCamera(core, False)
    depth = DepthRenderCamera(core, DepthRange(cam.near + 0.01, cam.far - 0.01))
    X_WC = camera_pose(cam.position, cam.target)
    sensor = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), RigidTransform(X_WC), color, depth))
    sensor.set_name("camera")
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    K = intrinsics(cam.width, cam.height, cam.fov_y_deg)

    pose_logger = add_pose_logger(builder, plant, arm)

    vis = None
    if meshcat is not None:
        vis = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                             MeshcatVisualizerParams(role=Role.kIllustration,
                                                                     publish_period=1 / 30))
        set_default_view(meshcat)
    diagram = builder.Build()
    diagram.set_name(f"dishbot_{scenario.name}")
    return Handles(diagram=diagram, plant=plant, scene_graph=scene_graph, arm=arm, objects=objects,
                   bodies=bodies, command=command, camera=sensor, visualizer=vis, pose_logger=pose_logger,
                   X_WC=X_WC, K=K, scenario=scenario)


def _renderer(lights):
    """A VTK render engine with `lights` (scene.variation.Light; None or empty: VTK's default
    headlight)."""
    from pydrake.geometry import LightParameter, MakeRenderEngineVtk, RenderEngineVtkParams

    vtk = RenderEngineVtkParams()
    if lights:
        vtk.lights = [LightParameter(type="directional", frame=li.frame, direction=list(li.direction),
                                     intensity=float(li.intensity)) for li in lights]
    return MakeRenderEngineVtk(vtk)


def apply_sample(h: Handles, context, sample) -> None:
    """Put the randomised world `sample` (scene.variation.WorldSample) into `context` (a root
    Context of `h.diagram` holding the nominal values): every object's friction and mass, the
    arm joints' PD gains and constant offsets, the camera's true pose (the sensor renders from
    it; `Handles.X_WC` stays the nominal pose the robot believes in) and the lights. The
    values are those a diagram built with the draw written into its model files would have
    (the PD gains go into the model: see below). With lights, the camera's render engine with
    them replaces the Context's (without: the Context keeps the default-light engine of the
    model, `model_renderer`, scene/station.py)."""
    from pydrake.geometry import RoleAssign
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import CoulombFriction
    from pydrake.multibody.tree import PdControllerGains, RotationalInertia, SpatialInertia

    plant, sg = h.plant, h.scene_graph
    plant_context = plant.GetMyMutableContextFromRoot(context)
    sg_context = sg.GetMyMutableContextFromRoot(context)
    inspector = sg.model_inspector()
    for o in h.scenario.objects:
        drawn = sample.object(o.name)
        body = h.bodies[o.name]
        mass, inertia = _inertial(o, drawn.mass)
        com = body.default_com()
        I_Bcm = RotationalInertia(inertia["ixx"], inertia["iyy"], inertia["izz"], 0.0, 0.0, 0.0)
        body.SetSpatialInertiaInBodyFrame(plant_context, SpatialInertia.MakeFromCentralInertia(mass, com, I_Bcm))
        mu = float(f"{drawn.friction:.6g}")
        for gid in plant.GetCollisionGeometriesForBody(body):
            props = inspector.GetProximityProperties(gid)
            if props is None or not props.HasProperty("material", "coulomb_friction"):
                continue
            props = type(props)(props)
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            sg.AssignRole(sg_context, plant.get_source_id(), gid, props, RoleAssign.kReplace)
    # The PD gains are the one draw set on the model, not in the Context: pydrake (1.51) binds
    # only JointActuator.set_controller_gains(gains), which the plant reads as it steps (the
    # station resets every episode, so the gains are always its seed's).
    for i, name in enumerate(ARM_JOINTS):
        kp, kd = ARM_GAINS[name]
        g = float(sample.arm_gain_scale[i])
        plant.GetJointActuatorByName(f"{name}_motor", h.arm).set_controller_gains(PdControllerGains(p=kp * g, d=kd * g))
    offset = np.zeros(plant.num_actuated_dofs(h.arm))
    offset[: len(ARM_JOINTS)] = sample.joint_offset
    h.command.set_offset(h.command.GetMyMutableContextFromRoot(context), offset)
    h.camera.SetX_PB(h.camera.GetMyMutableContextFromRoot(context), RigidTransform(np.asarray(sample.X_WC_true, float)))
    if sample.lights:
        if sg.HasRenderer(sg_context, RENDERER):
            sg.RemoveRenderer(sg_context, RENDERER)
        sg.AddRenderer(sg_context, RENDERER, _renderer(sample.lights))


def model_renderer(h: Handles) -> None:
    """The camera's render engine with the renderer's default light in the model of
    `h.diagram` (once): Contexts made from then on render with it. `build_diagram` leaves
    it out: a renderer in the model is copied into every Context made, cloned and restored
    (about 0.15 s of a world's build), and a randomised world replaces it with its lights."""
    sg = h.scene_graph
    if not sg.HasRenderer(RENDERER):
        sg.AddRenderer(RENDERER, _renderer(None))
