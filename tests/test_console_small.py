"""Textual conventions and small screens: at 80x24 every panel keeps its title, the belief
table scrolls, dialogs do not cut their own text (at 80x24 and 160x45), the focus is visible."""

from __future__ import annotations

import pytest

from console.app import OperatorApp
from sessions.setup import open_episode

from tests.helpers import run_async

PANELS = {"#camera": "scene (world model)", "#status": "status", "#plan": "plan", "#belief": "belief",
          "#log": "log", "#reward": "reward"}


def make_app(tmp_path, world="eight-cups", record=True):
    path = str(tmp_path / ("a-long-folder-name-for-the-session-files" + "-x" * 12) / "session.mcap")
    if record:
        (tmp_path / path.split("/")[-2]).mkdir()
    episode = open_episode(env="simulated", source=world, planner="heuristic", params={},
                           seed=0, steps=10, record=path if record else None)
    return OperatorApp(episode, planner="heuristic", params={}, record_path=path if record else None)


async def settle(app, pilot):
    for _ in range(2):
        await app.workers.wait_for_complete()
        await pilot.pause()


def screen_rows(app) -> list[str]:
    """The screen as the terminal shows it, one string per line (docs/console_screenshot.py)."""
    from docs.console_screenshot import screen_lines

    return ["".join(seg.text for seg in line) for line in screen_lines(app)]


def screen_text(app) -> str:
    return "\n".join(screen_rows(app))


def shows_whole(app, text: str) -> bool:
    """All of `text` is inside the open dialog on screen (wrapped anywhere, even mid-word)."""
    box = app.screen.query_one(".dialog").region
    inside = "".join(row[box.x + 1:box.right - 1] for row in screen_rows(app)[box.y:box.bottom])
    return "".join(text.split()) in "".join(inside.split())


@run_async
async def test_at_80x24_every_panel_keeps_its_title_and_the_belief_table_scrolls(tmp_path):
    app = make_app(tmp_path, record=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(app, pilot)
        rows = screen_rows(app)
        for selector, title in PANELS.items():
            panel = app.query_one(selector)
            assert panel.region.height >= 3 and panel.region.bottom <= 23, selector
            assert panel.styles.border_top[0] not in ("", "none"), selector  # a border to hold the title
            top = rows[panel.region.y]
            assert title[:10] in top[panel.region.x:panel.region.right], (selector, top)
        table = app.query_one("#belief")
        assert table.row_count == 8 and table.max_scroll_y > 0  # 8 cups, fewer lines: it scrolls
        table.focus()
        for _ in range(table.row_count):  # arrow keys scroll the focused table
            await pilot.press("down")
        await pilot.pause()
        assert table.scroll_y == table.max_scroll_y
        assert "cup8" in screen_text(app)


@pytest.mark.parametrize("size", [(80, 24), (160, 45)])
@run_async
async def test_dialogs_do_not_cut_their_own_text(tmp_path, size):
    app = make_app(tmp_path)
    async with app.run_test(size=size) as pilot:
        await settle(app, pilot)
        await pilot.press("q")
        await pilot.pause()
        question = app.screen.question
        assert app.record_path in question and "closed either way" in question
        assert shows_whole(app, question), screen_text(app)
        await pilot.press("n")
        await pilot.press("f")
        await pilot.pause()
        assert shows_whole(app, app.screen.question), screen_text(app)
        await pilot.press("n")
        await pilot.press("o")
        await settle(app, pilot)
        intro = str(app.screen.query_one(".question").render())
        assert shows_whole(app, intro), screen_text(app)
        screen = screen_text(app)
        assert all(c.label in screen for c in app.screen.choices[:3])  # the first options, whole
        await pilot.press("escape")
        await pilot.press("question_mark")
        await pilot.pause()
        assert shows_whole(app, "\n".join(app.HELP_TEXT.splitlines()[:4])), screen_text(app)


@run_async
async def test_the_focus_is_visible(tmp_path):
    app = make_app(tmp_path, record=False)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(app, pilot)
        seen = set()
        for _ in range(4):
            await pilot.press("tab")
            await pilot.pause()
            focused = app.focused
            panel = next((a for a in focused.ancestors_with_self if a.id in ("plan", "belief", "log")), None)
            if panel is None:
                continue
            seen.add(panel.id)
            others = [app.query_one(f"#{p}") for p in ("plan", "belief", "log") if p != panel.id]
            assert panel.styles.border_top[0] == "heavy"
            assert all(o.styles.border_top[0] != "heavy" for o in others)
        assert seen == {"plan", "belief", "log"}
