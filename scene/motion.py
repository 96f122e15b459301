"""Running one LIFT or WASH through the robot's side of the station (scene/robot.py): the motion
phases, progress reports and what the hand senses (docs/drake-world.md, "Physics and control"
and "How a grasp is chosen").

The grasp is chosen before the arm moves (`scene.grasping.GraspPlanner`); a grasp known
infeasible is not attempted (`ActionOutcome.infeasible`). The controllers then track the
plan's joint waypoints phase by phase:

    approach  home -> pre-grasp (14 cm back along the hand's axis)
    descend   pre-grasp -> half-way -> grasp (fingers open)
    close     fingers to "closed" (past any object: the torque saturates at the caps)
    lift      20 cm straight up; the hand senses whether it holds something
    observe   (LIFT) hold, render the observation frame, call `observe(frame)`
    place     (LIFT) lower where it picked until the wrist feels the table take it (a contact
              well above the table: back up, move away from it, come down again; `_put_down`)
    carry     (WASH) via-point, over the dishwasher, lower to the release height
    release   open the fingers
    retreat   back along the descent (at the table) or straight up (over the dishwasher)
    home      to the home pose, out of the camera's view

The simulation always advances in slices of at most `PROGRESS_SLICE_S` simulated seconds
(whether or not a `progress` callback is given, so the same seed gives the same bits), and
`progress(MotionProgress)` is called at every phase start and after every slice.

**The hand** decides what was grasped, as a real Jaco can sense it: after closing and lifting,
the finger joint positions. A finger that closes on nothing runs to its stop near the closed
command; fingers that all pass `FINGER_EMPTY` mean the hand is empty. The hand is read after the
lift, after LIFT's hold and before WASH's release (`ActionOutcome.hand`); the motion goes on
only while the hand holds something (an empty hand opens and retreats).

**Only the robot's side steers**: this module reads the joint encoders, the fingers, the
wrist's load, the camera and the clock (`scene.robot.Robot`) and never imports the simulator's
truth (scene/truth.py; tests/test_architecture.py checks it). The world judges what the motion
did from the truth (`DrakeWorld.execute`: pushed or knocked neighbours, where the object ended)
through `checkpoint(name, hand_holding)`, which the motion calls after the descent
("descended"), after the lift ("lifted") and as the arm sets off home ("home"), and whose
answer it ignores.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from scene.controllers import IKFailure, smooth_trajectory
from scene.grasping import GraspPlan, GraspPlanner, Infeasible
from scene.layout import (BLOCKED_M, CARRY_Z, DISHWASHER_SLOTS, DISHWASHER_XY, FINGER_CLOSED, FINGER_OPEN, HOME,
                          LIFT_HEIGHT, PUT_ABOVE, RELEASE_ABOVE_FLOOR, RELEASE_LAYER)
from scene.robot import Robot
from scene.datatypes import Frame, MotionProgress

PROGRESS_SLICE_S = 0.25
# A finger closing on nothing goes to its stop at about 1.5 rad (the closed command); on a cup
# it stops near 0.7-1.1 rad (measured: docs/drake-world.md). Every finger past this: empty hand.
FINGER_EMPTY = 1.3
# Putting back (LIFT): fast to PUT_SLOW_FROM above the put pose, then at PUT_SPEED on to at most
# PUT_BELOW below the pick point, stopping when the wrist's vertical load drops CONTACT_DROP_N
# below its held value (the load jitters by about 1 N while moving; pressed on the table it
# falls by 20-45 N within 0.25 s: measured, docs/drake-world.md).
SENSE_SLICE_S = 0.01
PUT_SLOW_FROM = 0.04
PUT_BELOW = 0.02
PUT_SPEED = 0.06        # m/s
CONTACT_DROP_N = 6.0
FINGER_OPENED_TOL = 0.25  # rad: a finger this far past the open command has not opened yet
# A put-down contact more than PUT_HIGH_M above the put pose is not the table: the held object
# rests on a neighbour (a rim, straws, a duck; measured 4-12 cm up in clutter, while an object
# that slipped in the hand met the table at most 3.6 cm up in the randomised put-back cases:
# docs/drake-world.md, "Putting an object back"). The hand then backs up PUT_BACK_UP_M above
# where it stopped, moves PUT_SHIFT_M away from where the wrist felt the contact and comes down
# again, at most PUT_TRIES descents in all. A contact met again within PUT_SAME_M of the same
# height after moving away is the table (the object hangs that much lower in the hand).
PUT_HIGH_M = 0.04
PUT_BACK_UP_M = 0.03
PUT_SHIFT_M = 0.03
PUT_TRIES = 3
PUT_SAME_M = 0.01
PUT_SIDEWAYS = 0.25     # a felt force this much sideways (of its size) says which way is away (`_felt_away`)
# A blocked descent: where the hand was touched, from the wrist's wrench (`felt_contact`).
FELT_MIN_N = 5.0        # N: a smaller change of the wrist's force localises nothing (the whole hand front is felt)
FELT_RADIUS = 0.012     # m: the felt contact line thickened by this (the lever's error: about 1 cm, see felt_contact)
HAND_RADIUS = 0.06      # m: the open hand's reach from its axis (fingers open), for an unlocalised contact
FELT_STEP = 0.01        # m: rings of the felt stretch this far apart along it
FINGERTIP_BEYOND = 0.03  # m: the open fingertips reach this far past the grasp point along the hand's axis

# Segment durations (s).
T_APPROACH, T_DESCEND, T_CLOSE, T_RAISE = 1.6, 1.0, 0.6, 0.9
T_CARRY, T_LOWER, T_OPEN, T_RETREAT, T_HOME = 1.6, 0.8, 0.4, 0.6, 1.4
T_HOLD = 0.3
# LIFT's release on the table opens the fingers this slowly (s): opened in T_OPEN (0.4 s) the
# fingers flicked a duck held tilted (12-15 degrees) over its ring of feet; opened in 1.2 s it
# settles on them (docs/drake-world.md, "Putting an object back": ducks 7/40 -> 4/40 fell).
T_PUT_OPEN = 1.2


@dataclasses.dataclass
class MotionReport:
    """What one LIFT or WASH came to, as the robot knows it."""

    fault: str | None                  # the first fault the robot sensed (None: it went through)
    infeasible: bool = False           # known before moving: the arm did not move (fault says why)
    sensed: dict | None = None         # a failure's cause the robot sensed, with where (felt_contact)
    grasp: dict | None = None          # the grasp's summary (GraspPlan / Infeasible .summary())
    hand: dict | None = None           # the hand's readings and verdicts
    frame: Frame | None = None         # LIFT: the frame taken while holding the object up

    @property
    def note(self) -> str | None:
        """LIFT: how it was put back when not where it was picked (the put-down's retries)."""
        return ((self.hand or {}).get("put_down") or {}).get("note")


def execute_action(robot: Robot, planner: GraspPlanner, kind: str, target, *, observe=None, obstacles=None,
                   plan=None, progress=None, checkpoint=None, wall0: float | None = None) -> MotionReport:
    """Run LIFT or WASH of the object at the `target` point (world, (3,), finite): the grasp
    `plan`, or when None the planner's best among the perceived `obstacles`; `observe(frame)`
    while a LIFT holds the object up; `progress(MotionProgress)` (module docstring); `checkpoint`
    (module docstring)."""
    wall0 = time.perf_counter() if wall0 is None else wall0
    if plan is None:
        plan = planner.plan(target, obstacles)
    if isinstance(plan, Infeasible):
        return MotionReport(plan.reason, infeasible=True, grasp=plan.summary())
    grasp = plan.summary()
    if kind == "WASH":
        carry = carry_waypoints(robot, planner, plan)
        if isinstance(carry, str):
            return MotionReport(carry, infeasible=True, grasp=grasp)

    def note(name, holding=None):
        if checkpoint is not None:
            checkpoint(name, holding)

    m = _Motion(robot, progress, wall0)
    q = plan.q
    hand: dict = {}
    frame = None
    sensed = None
    fault = m.run("approach", [q["pre"]], [T_APPROACH])
    free = robot.wrist_wrench()                           # the hand's own load, before anything touches it
    if fault is None:
        fault = m.run("descend", [q["mid"], q["grasp"]], [T_DESCEND / 2, T_DESCEND / 2])
    at = "table"                                          # where the hand is: table | up | dishwasher
    if fault is None:
        note("descended")
        miss = np.linalg.norm(robot.grasp_point() - plan.grasp_point)
        if miss > BLOCKED_M:
            fault = f"collision while descending: the hand stopped {miss * 100:.0f} cm short of the grasp point"
            sensed = felt_contact(robot, plan, free, float(miss))
    if fault is None:
        fault = m.run("close", [_with_fingers(q["grasp"], FINGER_CLOSED)], [T_CLOSE])
    if fault is None:
        fault = m.run("lift", [_with_fingers(q["up"], FINGER_CLOSED)], [T_RAISE])
        at = "up"
    if fault is None:
        hand["after_lift"] = hand_reading(robot)
        note("lifted", hand["after_lift"]["holding"])
        if not hand["after_lift"]["holding"]:
            fault = "grasp failed: the fingers closed on nothing"
    if fault is None and kind == "LIFT":
        m.phase("observe")
        held: list = []                                   # the wrist's wrench while holding the object up
        fault = m.run(None, [_with_fingers(q["up"], FINGER_CLOSED)], [T_HOLD], slice_s=SENSE_SLICE_S,
                      sample=lambda: held.append(robot.wrist_wrench()))
        if fault is None:
            hand["after_hold"] = hand_reading(robot)
            if not hand["after_hold"]["holding"]:
                fault = "the hand lost the object while holding it up"
        if fault is None:
            frame = robot.render()
            if observe is not None:
                observe(frame)
            half = held[len(held) // 2:]
            held_wrench = (np.mean([h[0] for h in half], axis=0), np.mean([h[1] for h in half], axis=0))
            fault = _put_down(robot, planner, m, plan, held_wrench, hand)
            at = "table"
        if fault is None:
            hand["after_place"] = hand_reading(robot)
            if not hand["after_place"]["holding"]:
                fault = "the hand lost the object while putting it back"
        if fault is None:
            fault = _release_on_table(robot, m, hand)
        put = hand.get("put_down") or {}
        if fault is None and put.get("unreached"):
            fault = (f"put down on something {put['grasp_point_dz_m'] * 100:.0f} cm above the table: "
                     f"the table could not be reached in {len(put['tries'])} tries")
    if fault is None and kind == "WASH":
        q_via, q_over, q_low = carry
        fault = m.run("carry", [_with_fingers(q_via, FINGER_CLOSED), _with_fingers(q_over, FINGER_CLOSED)],
                      [T_CARRY / 2, T_CARRY / 2])
        if fault is None:
            hand["after_carry"] = hand_reading(robot)
            if not hand["after_carry"]["holding"]:
                fault = "the hand lost the object while carrying"
        if fault is None:
            fault = m.run(None, [_with_fingers(q_low, FINGER_CLOSED)], [T_LOWER])
            at = "dishwasher"
        if fault is None:
            hand["before_release"] = hand_reading(robot)
            fault = m.run("release", [_with_fingers(q_low, FINGER_OPEN)], [T_OPEN])
    hand["holding"] = bool(_hand_verdict(kind, hand))
    # Retreat: open, back out, home (also after a fault, unless the physics diverged).
    if fault is None or not fault.startswith("diverging"):
        back = _retreat(robot, planner, m, plan, at, np.array((hand.get("put_down") or {}).get("shift", [0.0, 0.0, 0.0])))
        if back is None:
            note("home")
            back = m.run("home", [HOME], [T_HOME])
        fault = fault or back
    if kind == "WASH" and hand.get("after_lift", {}).get("holding"):
        robot.set_placed(robot.placed() + 1)   # that spot is taken, whatever happened after the grasp
    return MotionReport(fault, grasp=grasp, hand=hand, frame=frame, sensed=sensed)


def felt_contact(robot: Robot, plan: GraspPlan, free, short_m: float) -> dict:
    """Where a blocked descent was touched, from what the wrist senses (`Robot.wrist_wrench`).

    `free` is the wrist's wrench before the descent (the hand's own load); the change since is
    the contact's force on the hand, dF = -(F - F_free), and its torque about the wrist point,
    r x dF = -(T - T_free) (the hand's own load moves with the hand: its wrench about the wrist
    is the same). The contact lies on the line through the wrist point + r_perp, r_perp =
    dF x dT / |dF|^2, along dF; where along it is not measured, so the felt obstacle is that
    line's stretch within the hand's length (wrist to just past the open fingertips), thickened
    by `FELT_RADIUS`. The wrist does not sense the torque about the hand's own axis (that is
    joint 6's motor torque), which puts the line up to about 1 cm off for a contact force 20-30
    degrees from the axis (the straws': 29 N across, 84 N along). A change below `FELT_MIN_N`
    localises nothing: then the whole front of the hand (its axis out to `HAND_RADIUS`) is felt.

    Returns {"cause", "short_m", "force_n", "localised", "points" (N, 3 world: rings of "ring"
    points, `FELT_STEP` apart along the stretch), "ring"}: the obstacle any other grasp of this
    object must keep clear of (scene/grasping.py, `felt`)."""
    F0, T0, _ = free
    F1, T1, w = robot.wrist_wrench()
    dF, dT = -(F1 - F0), -(T1 - T0)
    a = plan.axis / np.linalg.norm(plan.axis)               # wrist -> fingers
    length = float((robot.grasp_point() - w) @ a) + FINGERTIP_BEYOND
    f = float(np.linalg.norm(dF))
    localised = f >= FELT_MIN_N
    if localised:
        u = dF / f
        p0 = w + np.cross(dF, dT) / f ** 2
        ua = float(u @ a)
        if abs(ua) > 0.3:        # the line crosses the hand's length: its stretch from wrist to fingertips
            s0, s1 = (0.0 - (p0 - w) @ a) / ua, (length - (p0 - w) @ a) / ua
        else:                    # nearly across the hand: a hand's width either side of the nearest point
            s0 = float(-(p0 - w) @ u)
            s0, s1 = s0 - HAND_RADIUS, s0 + HAND_RADIUS
        ends, radius = [p0 + s0 * u, p0 + s1 * u], FELT_RADIUS
    else:
        ends, radius = [w, w + length * a], HAND_RADIUS
    e = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e /= np.linalg.norm(e)
    e2 = np.cross(a, e)
    ring = np.array([radius * (math.cos(k * math.pi / 4) * e + math.sin(k * math.pi / 4) * e2) for k in range(8)])
    # rings along the stretch, FELT_STEP apart (their hull is the two end rings' hull), so that
    # the part of the stretch the camera sees empty can be left out (sessions/drake_env.py)
    count = max(2, int(math.ceil(float(np.linalg.norm(ends[1] - ends[0])) / FELT_STEP)) + 1)
    centres = ends[0] + np.linspace(0.0, 1.0, count)[:, None] * (ends[1] - ends[0])
    points = (centres[:, None, :] + ring[None]).reshape(-1, 3)
    return {"cause": f"the descent stopped {short_m * 100:.0f} cm short ({plan.candidate})",
            "short_m": round(short_m, 4), "force_n": round(f, 1), "localised": bool(localised),
            "points": points, "ring": len(ring)}


def hand_reading(robot: Robot) -> dict:
    """What the hand senses now: finger joint positions (rad); holding = not every finger has
    run past FINGER_EMPTY (a finger closing on nothing goes to its stop)."""
    f = robot.fingers()
    return {"fingers_rad": [round(float(v), 3) for v in f], "holding": bool(np.any(f < FINGER_EMPTY)),
            "sim_time": round(robot.time, 3)}


def carry_waypoints(robot: Robot, planner: GraspPlanner, plan: GraspPlan):
    """(via, over, release) joint waypoints of a WASH after `plan`'s lift, or a reason.

    Release spots: the four quarters of the dishwasher in turn (the robot remembers where it
    put things: `Robot.placed`); from the fifth on, one layer higher. A tilted hand holds the
    object tilted: release a little higher (its low side hangs lower)."""
    placed = robot.placed()
    slot, layer = placed % 4, placed // 4
    dx, dy = DISHWASHER_SLOTS[slot]
    dw = np.array([DISHWASHER_XY[0] + dx, DISHWASHER_XY[1] + dy, 0.0])
    over = dw + [0, 0, CARRY_Z]
    g = plan.grasp_point
    mid = (g + [0, 0, LIFT_HEIGHT] + over) / 2
    mid[2] = CARRY_Z
    tilt = math.radians(plan.candidate.tilt_deg)
    rel_z = 0.01 + RELEASE_ABOVE_FLOOR + g[2] + RELEASE_LAYER * min(layer, 1) + 0.04 * math.sin(tilt)
    try:
        q_via = _ik(planner, mid, plan.q["up"])
        q_over = _ik(planner, over, q_via)
        q_low = _ik(planner, dw + [0, 0, rel_z], q_over)
    except IKFailure as exc:
        return f"carry to the dishwasher: {exc}"
    return q_via, q_over, q_low


def _ik(planner: GraspPlanner, p, q_seed, yaw=None) -> np.ndarray:
    """IK for the grasp point at `p` (fingers down), fingers kept at the seed's."""
    q6 = planner.kin.solve(p, q_seed, yaw=yaw)
    return np.concatenate([q6, q_seed[6:]])


def _with_fingers(q, f):
    q = q.copy()
    q[6:] = f
    return q


def _put_down(robot: Robot, planner: GraspPlanner, m, plan, held, hand: dict) -> str | None:
    """LIFT's place: lower the object where it was picked until the wrist senses something
    take it; if that is the table, stop there (docs/drake-world.md, "Putting an object back").

    Fast to `PUT_SLOW_FROM` above the put pose, then slowly on to `PUT_BELOW` below the pick
    point, reading the wrist's vertical load every `SENSE_SLICE_S`: when it falls
    `CONTACT_DROP_N` below the load measured while holding the object up (`held`: the wrist's
    mean (force, torque) then), the object (or a fingertip) rests on something, and the arm
    holds where its joints measure it to be. An object that slipped down in the hand meets the
    table early, and is neither pushed into it nor are the fingers wedged against it; one that
    did not reaches the put pose and is set down as before.

    A contact more than `PUT_HIGH_M` above the put pose (the robot knows the grasp point's
    height from its joints) is not the table but a neighbour under the held object: the hand
    backs up, moves `PUT_SHIFT_M` away from what the wrist felt (`_felt_away`) and
    comes down again, at most `PUT_TRIES` descents; a contact met again at the same height
    (within `PUT_SAME_M`) after moving away is taken for the table. hand["put_down"] records
    each try; "note" says where it was put down when moved, "unreached" that every try stopped
    high (then it is released there and the caller reports it)."""
    q = plan.q
    up, put = _with_fingers(q["up"], FINGER_CLOSED), _with_fingers(q["put"], FINGER_CLOSED)
    above = up + (put - up) * (1.0 - PUT_SLOW_FROM / (LIFT_HEIGHT - PUT_ABOVE))
    R = planner.kin.grasp_pose(q["put"])[:3, :3]
    g0 = np.asarray(plan.grasp_point, float)

    def pose(p, *seeds):       # the hand at p, as the put pose is turned, near the first seed that solves
        for k, seed in enumerate(seeds):
            try:
                return np.concatenate([planner.kin.solve_pose(p, R, seed, fallback=False, max_jump=0.3), put[6:]])
            except IKFailure:
                if k == len(seeds) - 1:
                    raise

    try:
        low = pose(g0 - [0.0, 0.0, PUT_BELOW], q["put"])
    except IKFailure:          # no pose lower down: the put pose is the lowest
        low = put
    held_load = float(held[0][2])
    loads: list = []

    def touched() -> bool:
        loads.append(robot.wrist_load())
        return loads[-1] < held_load - CONTACT_DROP_N

    fault = m.run("place", [above, low], [T_RAISE, (PUT_SLOW_FROM + PUT_BELOW) / PUT_SPEED],
                  slice_s=SENSE_SLICE_S, stop=touched)
    tries: list = []
    shift = np.zeros(3)
    rec = hand["put_down"] = {"held_load_n": round(held_load, 2), "tries": tries}
    while True:
        dz = float(robot.grasp_point()[2] - g0[2])
        tries.append({"stopped_on_contact": bool(m.stopped), "load_n": round(loads[-1], 2) if loads else None,
                      "grasp_point_dz_m": round(dz, 4), "shift_m": np.round(shift[:2], 4).tolist()})
        high = fault is None and m.stopped and dz > PUT_HIGH_M
        if high and len(tries) > 1 and abs(dz - tries[-2]["grasp_point_dz_m"]) < PUT_SAME_M:
            rec["note"] = (f"put down {np.linalg.norm(shift) * 100:.0f} cm beside where it was picked "
                           f"(the table met {dz * 100:.0f} cm above the put pose twice: taken to hang lower in the hand)")
            break
        if not high:
            if len(tries) > 1:
                rec["note"] = (f"put down {np.linalg.norm(shift) * 100:.0f} cm beside where it was picked: "
                               f"it met something {tries[0]['grasp_point_dz_m'] * 100:.0f} cm above the table there")
            break
        d, felt = _felt_away(robot, held)
        tries[-1].update(felt)
        if len(tries) >= PUT_TRIES or d is None:
            rec["unreached"] = True
            break
        g = robot.grasp_point()
        shift = shift + PUT_SHIFT_M * np.array([d[0], d[1], 0.0])
        back = g + [0.0, 0.0, PUT_BACK_UP_M]
        try:
            q_back = pose(back, robot.commanded(), up)
            q_over = pose(np.array([g0[0] + shift[0], g0[1] + shift[1], back[2]]), q_back, up)
            try:               # seeded by the put pose, 3 cm away (from q_over the joints jump too far)
                q_low = pose(g0 + shift - [0.0, 0.0, PUT_BELOW], put, q_over)
            except IKFailure:  # no pose lower down there: the put pose's height is the lowest
                q_low = pose(g0 + shift + [0.0, 0.0, PUT_ABOVE], put, q_over)
        except IKFailure as exc:
            rec["unreached"] = True
            rec["ik"] = str(exc)
            break
        fault = m.run(None, [q_back, q_over], [0.5, 0.6], slice_s=SENSE_SLICE_S)
        if fault is not None:
            break
        loads.clear()
        fault = m.run(None, [q_low], [(back[2] - g0[2] + PUT_BELOW) / PUT_SPEED], slice_s=SENSE_SLICE_S,
                      stop=touched)
    rec["shift"] = np.round(shift, 4).tolist()
    last = tries[-1]
    rec.update(stopped_on_contact=last["stopped_on_contact"], load_n=last["load_n"],
               grasp_point_dz_m=last["grasp_point_dz_m"])
    return fault


def _felt_away(robot: Robot, held) -> tuple[np.ndarray | None, dict]:
    """Which way (a unit (x, y) in the table plane) to move the held object away from what it
    rests on, from the change of the wrist's wrench since the hold (`held`; as in
    `felt_contact`: the contact force dF = -(F - F_held) and its torque about the wrist point
    r x dF = -(T - T_held)), with what was felt. A neighbour's rim or side pushes the object up
    and away from itself: the horizontal part of dF, when it is at least `PUT_SIDEWAYS` of |dF|.
    A flat top pushes straight up: then away from where the force acts, the point where its
    line (through w + dF x dT / |dF|^2, along dF) crosses the grasp point's height (the wrist is
    17 cm above it, and the torque about the hand's axis is not measured, so this is the rougher
    of the two). (None, ...) when the change is under `FELT_MIN_N`."""
    F1, T1, w = robot.wrist_wrench()
    dF, dT = -(F1 - held[0]), -(T1 - held[1])
    f = float(np.linalg.norm(dF))
    info = {"force_n": np.round(dF, 1).tolist()}
    if f < FELT_MIN_N:
        return None, info
    side = float(np.linalg.norm(dF[:2]))
    if side >= PUT_SIDEWAYS * f:
        return dF[:2] / side, info
    u, p0 = dF / f, w + np.cross(dF, dT) / f ** 2
    p0 = p0 + u * (robot.grasp_point()[2] - p0[2]) / u[2]
    info["felt_xy_m"] = np.round(p0[:2], 4).tolist()
    d = robot.grasp_point()[:2] - p0[:2]
    n = float(np.linalg.norm(d))
    return (d / n if n > 1e-3 else None), info


def _release_on_table(robot: Robot, m, hand: dict) -> str | None:
    """Open the fingers where the hand stands, slowly (`T_PUT_OPEN`); if the finger joints say
    some finger has not opened yet (pressed against the object), give them `T_OPEN` more before
    the retreat."""
    opened = _with_fingers(robot.commanded(), FINGER_OPEN)
    fault = m.run("release", [opened], [T_PUT_OPEN])
    if fault is None and np.max(robot.fingers()) > FINGER_OPEN + FINGER_OPENED_TOL:
        fault = m.run(None, [opened], [T_OPEN])
    hand["after_release"] = hand_reading(robot)
    return fault


def _hand_verdict(kind: str, hand: dict) -> bool:
    """The hand's own verdict on the grasp: it held the object through the lift (and LIFT's
    hold), and for a WASH through the carry, to over the dishwasher. An object the hand loses
    after that, while lowering it to the release height, falls into the dishwasher below it
    (gen-5-006: the fingers closed on nothing before the release, the cup lay in the
    dishwasher, and the robot had counted a failed grasp and the cup lost); `before_release`
    is still read and recorded."""
    keys = ("after_lift", "after_hold") if kind == "LIFT" else ("after_lift", "after_carry")
    return all(k in hand and hand[k]["holding"] for k in keys)


def _retreat(robot: Robot, planner: GraspPlanner, m, plan, at: str, shift=np.zeros(3)):
    """Open the fingers and get the hand out: back along the (checked) descent when it is at
    the table (moved by `shift` when the put-down moved), straight up elsewhere (the caller
    then sends it home). Returns a fault or None."""
    opened = _with_fingers(robot.commanded(), FINGER_OPEN)
    if at == "table":
        mid, pre = plan.q["mid"], plan.q["pre"]
        if np.any(shift):        # put down beside the pick point: back out along the same line from there
            R = planner.kin.grasp_pose(mid)[:3, :3]
            try:
                mid = np.concatenate([planner.kin.solve_pose(planner.kin.grasp_pose(mid)[:3, 3] + shift, R, opened,
                                                             fallback=False, max_jump=0.3), opened[6:]])
                pre = np.concatenate([planner.kin.solve_pose(planner.kin.grasp_pose(pre)[:3, 3] + shift, R, mid,
                                                             fallback=False, max_jump=0.3), opened[6:]])
            except IKFailure:
                mid, pre = plan.q["mid"], plan.q["pre"]
        return m.run("retreat", [opened, mid, pre], [T_OPEN, T_RETREAT / 2, T_RETREAT / 2])
    try:
        q_ret = _ik(planner, robot.grasp_point() + [0, 0, 0.12], opened)
    except IKFailure:   # no straight retreat: open and go home in joint space
        return m.run("retreat", [opened], [T_OPEN])
    return m.run("retreat", [opened, q_ret], [T_OPEN, T_RETREAT])


class _Motion:
    """Tracks joint trajectories through the robot in fixed slices, reporting progress."""

    def __init__(self, robot: Robot, progress, wall0: float):
        self.robot = robot
        self.progress = progress
        self.wall0 = wall0
        self.current = None

    def phase(self, name: str) -> None:
        self.current = name
        self._report()

    def _report(self) -> None:
        if self.progress is None:
            return
        r = self.robot
        self.progress(MotionProgress(phase=self.current, sim_time=r.time, wall_s=time.perf_counter() - self.wall0,
                               _render=r.render_rgb))

    def run(self, phase: str | None, waypoints: list, durations: list, *, slice_s: float = PROGRESS_SLICE_S,
            stop=None, sample=None) -> str | None:
        """Track a trajectory through `waypoints` from the current command (a new phase when
        `phase` is given); a fault reason if the state diverges, else None. The simulation
        advances in slices of `slice_s`; after each, `sample()` is called and, if `stop()` says
        so, the arm holds where it measures itself to be and the trajectory ends there
        (`self.stopped`). Progress is reported at least every PROGRESS_SLICE_S."""
        r = self.robot
        self.stopped = False
        if phase is not None:
            self.phase(phase)
        start = r.commanded()
        traj = smooth_trajectory(r.time, [start] + list(waypoints), durations)
        r.track(traj)
        end = traj.end_time()
        last = r.time
        try:
            while r.time < end - 1e-9:
                r.wait_until(min(end, r.time + slice_s))
                if sample is not None:
                    sample()
                if stop is not None and stop():
                    q = r.joints()           # the joint encoders
                    q[6:] = traj.value(r.time).ravel()[6:]
                    r.hold(q)
                    self.stopped = True
                    self._report()
                    break
                if r.time - last >= PROGRESS_SLICE_S - 1e-9 or r.time >= end - 1e-9:
                    last = r.time
                    self._report()
        except RuntimeError as exc:  # solver failure = diverged physics
            return f"diverging state (simulator: {str(exc).splitlines()[0][:120]})"
        fault = r.fault()
        return None if fault is None else f"diverging state ({fault})"
