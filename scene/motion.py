"""Running one LIFT or WASH on a `DrakeWorld`: the motion phases, progress reports and what the
hand senses (docs/drake-world.md, "Physics and control" and "How a grasp is chosen").

The grasp is chosen before the arm moves (`scene.grasping.GraspPlanner`); a grasp known
infeasible is not attempted (`ActionOutcome.infeasible`). The controllers then track the
plan's joint waypoints phase by phase:

    approach  home -> pre-grasp (14 cm back along the hand's axis)
    descend   pre-grasp -> half-way -> grasp (fingers open)
    close     fingers to "closed" (past any object: the torque saturates at the caps)
    lift      20 cm straight up; the hand senses whether it holds something
    observe   (LIFT) hold, render the observation frame, call `observe(frame)`
    place     (LIFT) lower to 5 mm above where it picked
    carry     (WASH) via-point, over the dishwasher, lower to the release height
    release   open the fingers
    retreat   back along the descent (at the table) or straight up (over the dishwasher)
    home      to the home pose, out of the camera's view

The simulation always advances in slices of at most `PROGRESS_SLICE_S` simulated seconds
(whether or not a `progress` callback is given, so the same seed gives the same bits), and
`progress(Progress)` is called at every phase start and after every slice.

**The hand** decides what was grasped, as a real Jaco can sense it: after closing and lifting,
the finger joint positions. A finger that closes on nothing runs to its stop near the closed
command; fingers that all pass `FINGER_EMPTY` mean the hand is empty. The hand is read after the
lift, after LIFT's hold and before WASH's release (`ActionOutcome.hand`); the motion goes on
only while the hand holds something (an empty hand opens and retreats). The simulator's
truth is reported beside it (`held`, `reason`) for rewards, metrics and tests, never used to
steer the motion.
"""

from __future__ import annotations

import math
import time

import numpy as np

PROGRESS_SLICE_S = 0.25
# A finger closing on nothing goes to its stop at about 1.5 rad (the closed command); on a cup
# it stops near 0.7-1.1 rad (measured: docs/drake-world.md). Every finger past this: empty hand.
FINGER_EMPTY = 1.3
STILL_V = 0.02          # m/s: an object moving faster than this after the action "keeps moving"
# Putting back (LIFT): fast to PUT_SLOW_FROM above the put pose, then at PUT_SPEED on to at most
# PUT_BELOW below the pick point, stopping when the wrist's vertical load drops CONTACT_DROP_N
# below its held value (the load jitters by about 1 N while moving; pressed on the table it
# falls by 20-45 N within 0.25 s: measured, docs/drake-world.md).
SENSE_SLICE_S = 0.01
PUT_SLOW_FROM = 0.04
PUT_BELOW = 0.02
PUT_SPEED = 0.06        # m/s
PUT_ABOVE_PICK = 0.005  # scene.grasping.PUT_ABOVE: the put pose above the pick point
CONTACT_DROP_N = 6.0
FINGER_OPENED_TOL = 0.25  # rad: a finger this far past the open command has not opened yet


def execute_action(w, kind: str, target_xyz=None, observe=None, *, obstacles=None, plan=None, progress=None):
    """`DrakeWorld.execute` (see there). `w` is the DrakeWorld."""
    from scene import world as W
    from scene.grasping import Infeasible
    from scene.world import ActionOutcome

    wall0, sim0 = time.perf_counter(), w.time
    kind = kind.upper()
    extra: dict = {}

    def done(ok, reason, held=False, frame=None, target=None, **kw):
        fields = dict(extra)
        fields.update(kw)
        return ActionOutcome(ok=ok, reason=reason, held=held, frame_lifted=frame, sim_s=w.time - sim0,
                             wall_s=time.perf_counter() - wall0, target=target, **fields)

    if kind == "FINISH":
        return done(True, "finished")
    if kind not in ("LIFT", "WASH"):
        raise ValueError(f"unknown action kind {kind!r}")
    try:
        t = np.asarray(target_xyz, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        t = np.empty(0)
    if target_xyz is None or t.shape != (3,) or not np.all(np.isfinite(t)):
        return done(False, f"no valid target point ({target_xyz!r})", infeasible=True)
    target = w._nearest_object(t)
    if plan is None:
        plan = w.plan_grasp(t, obstacles)
    extra["grasp"] = plan.summary()
    if isinstance(plan, Infeasible):
        return done(False, plan.reason, target=target, infeasible=True)
    if kind == "WASH":
        carry = w._carry_waypoints(plan)
        if isinstance(carry, str):
            return done(False, carry, target=target, infeasible=True)

    m = _Motion(w, progress, wall0)
    before = w._poses()
    q = plan.q
    hand: dict = {}
    extra["hand"] = hand
    fault = m.run("approach", [q["pre"]], [W.T_APPROACH])
    if fault is None:
        fault = m.run("descend", [q["mid"], q["grasp"]], [W.T_DESCEND / 2, W.T_DESCEND / 2])
    at = "table"                                          # where the hand is: table | up | dishwasher
    if fault is None:
        extra["collided"] = w._arm_contacts(exclude=target)
        fault = w._disturbed(before, exclude=None)
        if fault:
            fault = f"collision while descending: {fault}"
    if fault is None:
        miss = np.linalg.norm(w._grasp_point() - plan.grasp_point)
        if miss > W.BLOCKED_M:
            fault = f"collision while descending: the hand stopped {miss * 100:.0f} cm short of the grasp point"
    if fault is None:
        fault = m.run("close", [w._with_fingers(q["grasp"], W.FINGER_CLOSED)], [W.T_CLOSE])
    held = False
    frame = None
    if fault is None:
        fault = m.run("lift", [w._with_fingers(q["up"], W.FINGER_CLOSED)], [W.T_RAISE])
        at = "up"
    if fault is None:
        held = target is not None and w._location(target, w._poses()[target]) == "hand"   # truth
        hand["after_lift"] = w._hand_reading()
        if not hand["after_lift"]["holding"]:
            fault = "grasp failed: the fingers closed on nothing"
        else:
            fault = w._disturbed(before, exclude=target)
    if fault is None and kind == "LIFT":
        m.phase("observe")
        held_load: list = []
        fault = m.run(None, [w._with_fingers(q["up"], W.FINGER_CLOSED)], [W.T_HOLD], slice_s=SENSE_SLICE_S,
                      sample=lambda: held_load.append(w._wrist_load()))
        if fault is None:
            hand["after_hold"] = w._hand_reading()
            if not hand["after_hold"]["holding"]:
                fault = "the hand lost the object while holding it up"
        if fault is None:
            frame = w.render()
            if observe is not None:
                observe(frame)
            fault = _put_down(w, m, plan, float(np.mean(held_load[len(held_load) // 2:])), hand)
            at = "table"
        if fault is None:
            hand["after_place"] = w._hand_reading()
            if not hand["after_place"]["holding"]:
                fault = "the hand lost the object while putting it back"
        if fault is None:
            fault = _release_on_table(w, m, hand)
    if fault is None and kind == "WASH":
        q_via, q_over, q_low = carry
        fault = m.run("carry", [w._with_fingers(q_via, W.FINGER_CLOSED), w._with_fingers(q_over, W.FINGER_CLOSED)],
                      [W.T_CARRY / 2, W.T_CARRY / 2])
        if fault is None:
            hand["after_carry"] = w._hand_reading()
            if not hand["after_carry"]["holding"]:
                fault = "the hand lost the object while carrying"
        if fault is None:
            fault = m.run(None, [w._with_fingers(q_low, W.FINGER_CLOSED)], [W.T_LOWER])
            at = "dishwasher"
        if fault is None:
            hand["before_release"] = w._hand_reading()
            fault = m.run("release", [w._with_fingers(q_low, W.FINGER_OPEN)], [W.T_OPEN])
    hand["holding"] = bool(_hand_verdict(kind, hand))
    # Retreat: open, back out, home (also after a fault, unless the physics diverged).
    if fault is None or not fault.startswith("diverging"):
        back = _retreat(w, m, plan, at)
        fault = fault or back
    if kind == "WASH" and held:
        w._washed += 1          # that spot is taken, whatever happened after the grasp
    extra["left_table"] = w._left_table(before)
    if fault is None and kind == "WASH":
        loc = w._location(target, w._poses()[target])
        if loc != "dishwasher":
            fault = f"{target} ended on the {loc}, not in the dishwasher"
    if fault is None and kind == "LIFT":
        X0, X = before[target], w._poses()[target]
        moved = np.linalg.norm(X[:2, 3] - X0[:2, 3])
        if w._location(target, X) != "table":
            fault = f"{target} not back on the table"
        elif X[:3, 2] @ X0[:3, 2] < math.cos(math.radians(W.TIP_DEG)):    # leans from how it stood (or lay)
            fault = f"{target} fell over when put back"
        elif moved > 0.05:
            fault = f"{target} put back {moved * 100:.1f} cm away"
    moving = w._still_moving()
    if moving:
        extra["moving"] = moving
        note = "; ".join(f"{n} still moving ({v * 100:.0f} cm/s)" for n, v in moving.items())
        fault = f"{fault}; {note}" if fault else note
    if fault is None:
        fault2 = w._disturbed(before, exclude=target)
        if fault2:
            return done(False, fault2, held, frame, target)
    return done(fault is None, fault or ("lifted and put back" if kind == "LIFT" else "in the dishwasher"),
                held, frame, target)


def _put_down(w, m, plan, held_load: float, hand: dict) -> str | None:
    """LIFT's place: lower the object where it was picked until the wrist senses the table
    take it, then stop there (docs/drake-world.md, "Putting an object back").

    Fast to `PUT_SLOW_FROM` above the put pose, then slowly on to `PUT_BELOW` below the pick
    point, reading the wrist's vertical load every `SENSE_SLICE_S`: when it falls
    `CONTACT_DROP_N` below the load measured while holding the object up (`held_load`), the
    object (or a fingertip) rests on something, and the arm holds where it measures itself to
    be. An object that slipped down in the hand meets the table early, and is neither pushed
    into it nor are the fingers wedged against it; one that did not reaches the put pose and
    is set down as before."""
    from scene import world as W
    from scene.controllers import IKFailure

    q = plan.q
    up, put = w._with_fingers(q["up"], W.FINGER_CLOSED), w._with_fingers(q["put"], W.FINGER_CLOSED)
    above = up + (put - up) * (1.0 - PUT_SLOW_FROM / (W.LIFT_HEIGHT - PUT_ABOVE_PICK))
    R = w.grasp_planner.kin.grasp_pose(q["put"])[:3, :3]
    try:
        low6 = w.grasp_planner.kin.solve_pose(plan.grasp_point - [0.0, 0.0, PUT_BELOW], R, q["put"],
                                              fallback=False, max_jump=0.3)
        low = np.concatenate([low6, put[6:]])
    except IKFailure:          # no pose lower down: the put pose is the lowest
        low = put
    slow_s = (PUT_SLOW_FROM + PUT_BELOW) / PUT_SPEED
    loads: list = []

    def touched() -> bool:
        loads.append(w._wrist_load())
        return loads[-1] < held_load - CONTACT_DROP_N

    fault = m.run("place", [above, low], [W.T_RAISE, slow_s], slice_s=SENSE_SLICE_S, stop=touched)
    hand["put_down"] = {"held_load_n": round(held_load, 2), "stopped_on_contact": bool(m.stopped),
                        "load_n": round(loads[-1], 2) if loads else None,
                        "grasp_point_dz_m": round(float(w._grasp_point()[2] - plan.grasp_point[2]), 4)}
    return fault


def _release_on_table(w, m, hand: dict) -> str | None:
    """Open the fingers where the hand stands; if the finger joints say some finger has not
    opened yet (pressed against the object), give them as long again before the retreat."""
    from scene import world as W

    opened = w._with_fingers(w.h.command.hold, W.FINGER_OPEN)
    fault = m.run("release", [opened], [W.T_OPEN])
    if fault is None and np.max(w._finger_q()) > W.FINGER_OPEN + FINGER_OPENED_TOL:
        fault = m.run(None, [opened], [W.T_OPEN])
    hand["after_release"] = w._hand_reading()
    return fault


def _hand_verdict(kind: str, hand: dict) -> bool:
    """The hand's own verdict on the grasp: it held the object through the lift (and LIFT's
    hold), and for a WASH still held it when it reached the release height."""
    keys = ("after_lift", "after_hold") if kind == "LIFT" else ("after_lift", "after_carry", "before_release")
    return all(k in hand and hand[k]["holding"] for k in keys)


def _retreat(w, m, plan, at: str):
    """Open the fingers and get the hand out: back along the (checked) descent when it is at
    the table, straight up elsewhere; then home. Returns a fault or None."""
    from scene import world as W
    from scene.controllers import IKFailure

    hold = w.h.command.hold
    opened = w._with_fingers(hold, W.FINGER_OPEN)
    if at == "table":
        return m.run("retreat", [opened, plan.q["mid"], plan.q["pre"]], [W.T_OPEN, W.T_RETREAT / 2,
                                                                         W.T_RETREAT / 2]) or \
            m.run("home", [w.home_q], [W.T_HOME])
    try:
        q_ret = w._ik(w._grasp_point() + [0, 0, 0.12], opened)
    except IKFailure:   # no straight retreat: open and go home in joint space
        return m.run("retreat", [opened], [W.T_OPEN]) or m.run("home", [w.home_q], [W.T_HOME])
    return m.run("retreat", [opened, q_ret], [W.T_OPEN, W.T_RETREAT]) or \
        m.run("home", [w.home_q], [W.T_HOME])


class _Motion:
    """Tracks joint trajectories on the world in fixed slices, reporting progress."""

    def __init__(self, w, progress, wall0: float):
        self.w = w
        self.progress = progress
        self.wall0 = wall0
        self.current = None

    def phase(self, name: str) -> None:
        self.current = name
        self._report()

    def _report(self) -> None:
        if self.progress is None:
            return
        from scene.world import Progress

        w = self.w
        self.progress(Progress(phase=self.current, sim_time=w.time, wall_s=time.perf_counter() - self.wall0,
                               _render=w._render_rgb))

    def run(self, phase: str | None, waypoints: list, durations: list, *, slice_s: float = PROGRESS_SLICE_S,
            stop=None, sample=None) -> str | None:
        """Track a trajectory through `waypoints` from the current command (a new phase when
        `phase` is given); a fault reason if the state diverges, else None. The simulation
        advances in slices of `slice_s`; after each, `sample()` is called and, if `stop()` says
        so, the arm holds where it measures itself to be and the trajectory ends there
        (`self.stopped`). Progress is reported at least every PROGRESS_SLICE_S."""
        from scene import world as W
        from scene.controllers import smooth_trajectory

        w = self.w
        self.stopped = False
        if phase is not None:
            self.phase(phase)
        start = w.h.command.hold
        traj = smooth_trajectory(w.time, [start] + list(waypoints), durations)
        w.h.command.set_trajectory(traj)
        end = traj.end_time()
        last = w.time
        try:
            while w.time < end - 1e-9:
                w.simulator.AdvanceTo(min(end, w.time + slice_s))
                if sample is not None:
                    sample()
                if stop is not None and stop():
                    q = w._arm_q()           # the joint encoders
                    q[6:] = traj.value(w.time).ravel()[6:]
                    w.h.command.set_hold(q)
                    self.stopped = True
                    self._report()
                    break
                if w.time - last >= PROGRESS_SLICE_S - 1e-9 or w.time >= end - 1e-9:
                    last = w.time
                    self._report()
        except RuntimeError as exc:  # solver failure = diverged physics
            return f"diverging state (simulator: {str(exc).splitlines()[0][:120]})"
        v = w.plant.GetVelocities(w.plant_context)
        if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > W.DIVERGE_V:
            return "diverging state (velocities out of bounds)"
        return None
