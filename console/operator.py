"""`OperatorApp`: nothing moves without the operator (or auto, which the operator turns on).

It drives a `sessions.episode.Episode` through one thread worker at a time (the episode is
not thread-safe, and every call goes to its `EpisodeThread`). Keys while the worker runs:
while the planner thinks, one of `a`, `o`, `r`, `f` is queued (it runs when the plan is
ready) and a further key is refused with a message; while the robot moves they are refused
(the plan they would act on does not exist yet, and a double-tapped `a` must not approve an
unseen plan); `space` takes effect at once (auto stops after the current step); `q` asks,
and if the robot is moving the app quits as soon as the step has been recorded.

Safe decisions: the override list opens on the planner's proposal and shows each legal
action's estimated value and its object's P(dirty), P(grasp) and occlusion; FINISH asks for
confirmation however it is chosen; `r` replans with a new, recorded planner seed and says so.
"""

from __future__ import annotations

from typing import Any

from textual import work
from textual.binding import Binding
from textual.screen import ModalScreen

from console.base import ConsoleApp
from console.episode_thread import EpisodeThread, MotionReporter
from console.messages import Moving, PlanReady, StepDone, WorkFailed, WorkFinished, WorkStarted
from console.summary import summary_lines
from console.widgets.camera_panel import CameraPanel
from console.widgets.dialogs import Confirm, SummaryScreen
from console.widgets.override import OverrideDialog
from console.widgets.plan import PlanPanel, value_text
from console.widgets.status import StatusPanel
from console.widgets.view import action_choices, plan_view, rows_at, snapshot_at, step_line
from planning.errors import DishbotError
from sessions.safefile import SessionWriteError
from planning.world import WorldModel

FINISH_QUESTION = ("Finish the episode now (FINISH)? Objects left on the table are scored as they "
                   "are: -5 for each dirty one.")


def _value(plan) -> str:
    return value_text(plan.value, plan.value_se)


class OperatorApp(ConsoleApp):
    BINDINGS = ConsoleApp.QUIT_AND_HELP + [
        Binding("a", "approve", "approve"),
        Binding("o", "override", "override"),
        Binding("r", "replan", "replan"),
        Binding("space", "toggle_auto", "auto", priority=True),
        Binding("f", "finish", "finish"),
    ] + ConsoleApp.CAMERA_BINDINGS

    PALETTE = [
        ("approve", "Approve the plan", "execute the planner's proposed action (a)"),
        ("override", "Override", "choose another legal action, with the planner's estimates (o)"),
        ("replan", "Replan", "plan again for the current belief with a new planner seed (r)"),
        ("toggle_auto", "Auto on/off", "the planner acts step after step until paused (space)"),
        ("finish", "Finish the episode", "FINISH now; asks first (f)"),
    ] + ConsoleApp.SHARED_PALETTE

    HELP_TEXT = """\
Operator mode: the planner proposes, you decide. Every decision
is recorded.

  a       approve: execute the planned action
  o       override: choose another legal action; the list opens
          on the proposal and shows each action's value (± its
          standard error) and its object's P(dirty), P(grasp)
          and occlusion
  r       replan: plan again with a new planner seed (the log
          says which; replay --verify repeats it)
  space   auto on/off: the planner acts until paused
  f       finish: end the episode now (FINISH; asks first)
  z       zoom: the camera and its legend on the whole screen
  v       after a LIFT: the frame taken while held up / after
  s       save the camera frame on screen as a PNG file
  tab     move the focus (plan tree, belief table, log)
  ctrl+p  the command palette: every command by name
  q       quit (asks; the session file is closed either way);
  ctrl+c  the same (twice: quit)
  ?       this help

The value of an action is the planner's estimate of the reward
of its look-ahead (T steps), {dirty_left:+g} for each dirty object still on
the table at the end of it - so even a good action can have a
negative value; compare it with FINISH now (the plan panel shows
both). V in the policy graph is the graph's own estimate of the
same from each node on.

While the planner thinks, one command key is queued and runs
when the plan is ready; more are refused with a message. While
the robot moves, command keys are refused (wait for the next
plan); the status panel shows the motion's phase, the simulated
time and the real-time factor, the camera the live view about
once a second. The policy graph is a tree: arrow keys move,
enter expands a node; each child is an observation edge to the
next layer's node (FINISH has none: it ends the episode).
Objects go by the robot's ids (obj1, ...), with the simulator's
name beside them where it knows it."""

    def __init__(self, episode: Any, *, planner: str, params: dict,
                 meshcat_url: str | None = None, record_path: str | None = None,
                 thread: EpisodeThread | None = None, pixels: str = "halfblock",
                 frame_dir=None) -> None:
        meta = getattr(episode, "meta", {}) or {}
        super().__init__(planner=planner, params=params, meshcat_url=meshcat_url, mode="operator",
                         simulated=meta.get("env") == "simulated", pixels=pixels,
                         frame_stem=f"dishbot-{meta.get('scenario') or meta.get('world') or 'frame'}",
                         frame_dir=frame_dir)
        self.episode = episode
        # The thread the episode was built on (a new one if the caller built it elsewhere,
        # which is fine for the simulated environment).
        self._owns_thread = thread is None
        self.thread = thread or EpisodeThread()
        self.record_path = record_path
        self.initial_world: WorldModel = episode.world
        self.initial_frame: bytes | None = getattr(episode, "frame_png", None)
        self.initial_perception: dict | None = meta.get("initial_perception")
        self.initial_names: dict = dict(meta.get("names") or {})
        self.records: list = list(episode.records)
        self.decision = None
        self.values: dict | None = None  # the decision's root action values (Episode.action_values)
        self.busy: str | None = None
        self.queued: str | None = None
        self.auto = False
        self.quit_pending = False
        self.closed = False
        self.final_summary: dict | None = None  # the environment's, once the episode ended

    # ---- lifecycle --------------------------------------------------------------------------
    def on_mount(self) -> None:
        super().on_mount()
        from sessions.naming import names_line

        env = {"simulated": "the simulated dynamics", "drake": "the Drake world"}.get(
            getattr(self.episode, "meta", {}).get("env"), "an environment")
        self.log_line(f"episode on {self.initial_world.name} in {env}: "
                      f"{len(self.initial_world.objects)} objects, {self._steps} steps, seed "
                      f"{getattr(self.episode, 'seed', '?')}"
                      + (f"; recording to {self.record_path}" if self.record_path else ""))
        if self.initial_names:
            self.log_line(f"robot ids (simulator's names): {names_line(self.initial_names)}", "dim")
        self._refresh(plan_note="planning...")
        self._start("planning", self._plan_worker)

    def on_unmount(self) -> None:
        self._close()
        if self._owns_thread and self.busy is None:
            self.thread.release(self.episode)
            self.thread.shutdown()

    @property
    def _steps(self) -> int:
        return int(getattr(self.episode, "steps", self.initial_world.episode_steps))

    @property
    def done(self) -> bool:
        return bool(self.records and self.records[-1].done) or bool(self.episode.done)

    def _close(self) -> None:
        """Close the session file (idempotent; never while the worker uses the episode)."""
        if not self.closed and self.busy is None:
            self.thread.call(self.episode.close)
            self.closed = True

    def _snapshot(self):
        return snapshot_at(
            self.initial_world, self.records, len(self.records),
            plan=self._plan_view(), steps=self._steps, done=self.done,
            initial_frame=self.initial_frame, initial_perception=self.initial_perception,
            names=self.initial_names,
        )

    def help_text(self) -> str:
        return self.HELP_TEXT.format(dirty_left=self.episode.world.rewards.dirty_left)

    def _plan_view(self):
        world = self.episode.world if self.decision is not None else None
        return plan_view(self.decision, values=self.values, world=world)

    def _refresh(self, plan_note: str = "") -> None:
        snap, previous = self._snapshot()
        self.show_snapshot(snap, previous, plan_note=plan_note, camera_note="no image yet")

    # ---- workers (thread) -------------------------------------------------------------------
    def _start(self, label: str, worker, *args) -> None:
        self.busy = label
        self.query_one(StatusPanel).busy(label)
        worker(*args)

    def _plan_and_values(self, replan: bool = False) -> PlanReady:
        """On the episode thread: a plan (or a replan) and the planner's value of every legal
        action for it (the plan panel and the override list show these same values)."""
        decision = self.thread.call(self.episode.replan if replan else self.episode.plan)
        values = self.thread.call(self.episode.action_values)
        return PlanReady(decision, values, replan_seed=self.episode.replan_seeds[-1] if replan else None)

    @work(thread=True, group="episode")
    def _plan_worker(self, replan: bool = False) -> None:
        try:
            self.post_message(self._plan_and_values(replan))
        except DishbotError as exc:
            self.post_message(WorkFailed("planning", str(exc)))
        finally:
            self.post_message(WorkFinished())

    @work(thread=True, group="episode")
    def _step_worker(self, action, chooser: str) -> None:
        try:
            reporter = MotionReporter(self.post_message)
            try:
                record = self.thread.call(self.episode.step, action, chooser=chooser, progress=reporter)
            except SessionWriteError as exc:  # the step happened; the session file stopped before it
                record = getattr(exc, "record", None)
                if record is None:
                    raise
                self.post_message(WorkFailed("recording", str(exc)))
            final = self.thread.call(self.episode.final_summary) if record.done else None
            self.post_message(StepDone(record, final))
            if not record.done and not self.quit_pending:
                self.post_message(WorkStarted("planning"))
                self.post_message(self._plan_and_values())
        except DishbotError as exc:
            self.post_message(WorkFailed("the step", str(exc)))
        finally:
            self.post_message(WorkFinished())

    # ---- worker messages --------------------------------------------------------------------
    def on_work_started(self, message: WorkStarted) -> None:
        self.busy = message.label
        self.query_one(StatusPanel).busy(message.label)
        if message.label == "planning":
            self.query_one(PlanPanel).show(None, note="planning...")

    def on_plan_ready(self, message: PlanReady) -> None:
        before = self._plan_view()
        self.decision, self.values = message.decision, message.values
        d, shown = message.decision, self._plan_view()
        if message.replan_seed is not None:
            was = "" if before is None else f"; before: {before.action} ({_value(before)})"
            self.log_line(f"replanned with planner seed {message.replan_seed}: {d.action} "
                          f"(value {_value(shown)}, {d.plan_s:.2f} s){was}", "bold")
        else:
            self.log_line(f"plan: {d.action} (value {_value(shown)}, {d.plan_s:.2f} s)", "dim")
        self._refresh()

    def on_moving(self, message: Moving) -> None:
        if self.busy is None:
            return  # a late message after the step was recorded
        self.query_one(StatusPanel).moving(message.phase, message.sim_s, message.rtf)
        if message.rgb is not None:
            self.query_one(CameraPanel).show_live(message.rgb, f"{self.busy.removeprefix('acting: ')}, "
                                                              f"{message.phase}")

    def on_step_done(self, message: StepDone) -> None:
        record = message.record
        self.records.append(record)
        self.decision, self.values = None, None
        style = "bold red" if record.fault else ("green" if record.reward > 0 else "")
        self.log_line(step_line(record, self.names_after()), style)
        self._refresh(plan_note="" if record.done else "planning...")
        if record.done:
            self.auto = False
            self.query_one(StatusPanel).auto = False
            self.final_summary = message.final
            self.log_line(f"episode finished after {len(self.records)} steps: total reward "
                          f"{record.total_reward:+.2f}" + self._final_text(message.final), "bold")
            self._show_summary()

    def summary_text(self) -> str:
        """The episode's summary, as printed after the console quits."""
        return "\n".join(summary_lines(self.initial_world.name, self.records, self.done, self.final_summary))

    def _show_summary(self) -> None:
        """At the end of the episode: the summary on screen (also in the browser with --web)."""
        if isinstance(self.screen, ModalScreen):  # a dialog is open: once it is closed
            self.set_timer(0.5, self._show_summary)
            return
        self.push_screen(SummaryScreen(self.summary_text()))

    def names_after(self) -> dict:
        snap, _ = self._snapshot()
        return snap.names

    @staticmethod
    def _final_text(summary: dict | None) -> str:
        from sessions.naming import labels

        if not summary:
            return ""
        names = summary.get("names") or {}
        keys = [k for k in ("in_dishwasher", "dirty_on_table", "clean_in_dishwasher") if k in summary]
        return "".join(f"; {k.replace('_', ' ')}: {labels(summary[k], names)}" for k in keys)

    def on_work_failed(self, message: WorkFailed) -> None:
        self.auto = False
        self.query_one(StatusPanel).auto = False
        self.say(f"{message.what} failed: {message.error}", "error")

    def on_work_finished(self, message: WorkFinished) -> None:
        self.busy = None
        self.query_one(StatusPanel).idle()
        if self.quit_pending:
            self._close()
            self.exit(0)
            return
        if self.queued is not None:
            command, self.queued = self.queued, None
            self.log_line(f"running queued command: {command}", "dim")
            self._run(command)
        elif self.auto and not self.done and not isinstance(self.screen, ModalScreen):
            self._run("auto")

    # ---- commands ---------------------------------------------------------------------------
    def _submit(self, command: str) -> None:
        """Run `command` now, queue it while the worker runs, or refuse it - always visibly."""
        if self.done:
            self.say(f"{command}: the episode is over (q quits)", "warning")
            return
        if self.busy is not None:
            if self.busy.startswith("acting"):
                # The robot is moving: the next proposal does not exist yet, so nothing is
                # queued that would act on a plan the operator has not seen.
                self.say(f"{command} refused: the robot is moving ({self.busy}); "
                         "wait for the next plan", "warning")
            elif self.queued is None and not self.quit_pending:
                self.queued = command
                self.say(f"{command} queued: runs after {self.busy}")
            else:
                self.say(f"{command} refused: busy with {self.busy}"
                         + (f", {self.queued} already queued" if self.queued else ""), "warning")
            return
        self._run(command)

    def _run(self, command: str) -> None:
        if self.done:
            return
        if command == "replan":
            self.query_one(PlanPanel).show(None, note="replanning with a new planner seed...")
            self._start("replanning", self._plan_worker, True)
        elif command in ("approve", "auto"):
            if self.decision is None:
                self.say("no plan to approve: press r to replan", "warning")
                self.auto = False
                self.query_one(StatusPanel).auto = False
                return
            if command == "approve" and self.decision.action.kind == "FINISH":
                self._confirm_finish()  # ending the episode is asked, however it is chosen
                return
            chooser = "planner" if command == "auto" else "operator-approve"
            self._start(f"acting: {self.decision.action}", self._step_worker, None, chooser)
        elif command == "finish":
            self._confirm_finish()
        elif command == "override":
            self._open_override()

    def _open_override(self) -> None:
        """The override list, with the values estimated with the plan (the plan panel's)."""
        actions = [str(a) for a in self.episode.legal_actions()]
        planned = None if self.decision is None else str(self.decision.action)
        rows = rows_at(self.initial_world, self.records, len(self.records))
        choices = action_choices(actions, rows, self.values, planned, self.names)
        note = "" if self.values else "(this planner gives no estimate per action)"
        self.push_screen(OverrideDialog(choices, note, dirty_left=self.episode.world.rewards.dirty_left),
                         self._override_chosen)

    def _confirm_finish(self) -> None:
        self.push_screen(Confirm(FINISH_QUESTION, yes="Finish", no="Cancel", role="finish"), self._finish_answered)

    def _finish_answered(self, yes: bool | None) -> None:
        if not yes:
            self.log_line("finish cancelled", "dim")
            return
        from planning.actions import FINISH

        self._act(FINISH)

    def _override_chosen(self, choice: str | None) -> None:
        if choice is None:
            self.log_line("override cancelled", "dim")
            return
        from planning.actions import Action

        action = Action.parse(choice)
        if action.kind == "FINISH":  # ends the episode: asked whichever way it is chosen
            self._confirm_finish()
            return
        self._act(action)

    def _act(self, action) -> None:
        """Execute the operator's choice: an approval if it is the proposal, else an override."""
        if self.busy is not None or self.done:
            self.say(f"{action} refused: " + ("the episode is over" if self.done else f"busy with {self.busy}"),
                     "warning")
            return
        if self.decision is not None and action == self.decision.action:
            self._start(f"acting: {action}", self._step_worker, None, "operator-approve")
        else:
            self._start(f"acting: {action} (override)", self._step_worker, action, "operator-override")

    def action_approve(self) -> None:
        self._submit("approve")

    def action_override(self) -> None:
        self._submit("override")

    def action_replan(self) -> None:
        self._submit("replan")

    def action_finish(self) -> None:
        self._submit("finish")

    def action_toggle_auto(self) -> None:
        if self.done:
            self.say("auto: the episode is over (q quits)", "warning")
            return
        self.auto = not self.auto
        self.query_one(StatusPanel).auto = self.auto
        if self.auto:
            self.log_line("auto on: the planner acts until paused (space)", "bold")
            if self.busy is None:
                self._run("auto")
        else:
            self.log_line("auto off" + (f": stops after {self.busy}" if self.busy else ""), "bold")

    async def action_quit(self) -> None:
        moving = self.busy is not None
        question = ("The robot is busy: quit when the current step is recorded?" if moving
                    else "Quit the console?")
        if self.record_path:
            question += f"\nThe session file {self.record_path} is closed either way."
        self.push_screen(Confirm(question), self._quit_answered)

    def _quit_answered(self, yes: bool | None) -> None:
        if not yes:
            self.log_line("quit cancelled", "dim")
            return
        if self.busy is not None:
            self.quit_pending = True
            self.auto = False
            self.queued = None
            self.say(f"quitting after {self.busy} finishes")
            return
        self._close()
        self.exit(0)
