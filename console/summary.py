"""The episode's summary for people: each step, the total reward and, once the episode ended,
where the simulator says the objects are. One text, shown in two places: in the console at the
end of the episode (a dialog: in the terminal and in the browser page of `--web`), and printed
after the console quits (`console/commands/console.py`)."""

from __future__ import annotations

from console.commands.run import final_lines


def summary_lines(name: str, records: list, done: bool, final: dict | None) -> list[str]:
    """`records` are the finished steps (StepRecords); `final` the environment's final summary
    (`Episode.final_summary()`), shown once the episode is `done`."""
    state = "finished" if done else "not finished"
    n = len(records)
    total = records[-1].total_reward if records else 0.0
    lines = [f"episode on {name}: {n} step{'' if n == 1 else 's'} ({state}), total reward {total + 0.0:+.2f}"]
    lines += ["  " + r.summary_line() for r in records]
    if done and final is not None:
        lines += final_lines(final)
    return lines
