"""Make the console screenshots: docs/console.svg (Textual's own) and docs/console.png, the
override list (docs/console-override.png) and the smallest terminal (docs/console-80x24.png
and .svg); or, with --web, a screenshot of the web console in headless Chromium.

    .venv/bin/python docs/console_screenshot.py [--env drake|simulated] [--seed 1] [--steps-before 1]
    .venv/bin/python docs/console_screenshot.py --web -o web.png [--keys a,o] [--wait REGEX]
                     [--size 1200x800] [--url URL] [-- CONSOLE ARGUMENTS...]

--web starts `dishbot console CONSOLE ARGUMENTS --web` on a free localhost port (or uses the
one at --url), opens it in headless Chromium (tests/browser.py), waits until the console has
drawn its first plan ("waiting for the operator" in its status panel: a plain `chromium
--screenshot` only ever captures textual-serve's splash, since the console takes seconds to
start), types the --keys one by one (each waited for: the console redraws), waits for --wait
if given, and saves the page as a PNG.

Runs the operator console headless on the built-in default scene (dirty-behind-clean),
approves the planner's first actions (the LIFT of the front cup: the camera panel then shows
the frame taken while it was held up, with its legend), saves the screen, then opens the
override list and saves that. The PNG is drawn from the same screen cells with Pillow
(DejaVu Sans Mono; ImageMagick is not installed here), so that it can be viewed where SVG
cannot.
"""

from __future__ import annotations

import argparse
import asyncio
import io
from pathlib import Path

HERE = Path(__file__).resolve().parent


def screen_lines(app):
    """The app's screen as lines of Rich segments (what export_screenshot renders)."""
    from rich.console import Console
    from rich.segment import Segment

    width, height = app.size
    console = Console(width=width, height=height, file=io.StringIO(), force_terminal=True,
                      color_system="truecolor", record=True, legacy_windows=False, safe_box=False)
    console.print(app.screen._compositor.render_update(full=True))
    segments = [seg for seg in console._record_buffer if not seg.control]
    return list(Segment.split_and_crop_lines(segments, width, pad=True))[:height]


def draw_png(lines, path: Path, font_size: int = 14) -> None:
    from PIL import Image, ImageDraw, ImageFont
    from rich.color import Color
    from rich.terminal_theme import MONOKAI

    fonts = {}
    for bold in (False, True):
        name = "DejaVuSansMono-Bold.ttf" if bold else "DejaVuSansMono.ttf"
        try:
            fonts[bold] = ImageFont.truetype(name, font_size)
        except OSError:
            import matplotlib

            fonts[bold] = ImageFont.truetype(
                str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name), font_size)
    cw = int(round(fonts[False].getlength("M")))
    ch = int(round(font_size * 1.25))
    width = max(sum(s.cell_length for s in line) for line in lines)
    image = Image.new("RGB", (width * cw, len(lines) * ch), MONOKAI.background_color)
    draw = ImageDraw.Draw(image)
    default_fg = MONOKAI.foreground_color
    default_bg = MONOKAI.background_color

    def rgb(color: Color | None, default):
        if color is None or color.is_default:
            return tuple(default)
        return tuple(color.get_truecolor(MONOKAI))

    for row, line in enumerate(lines):
        col = 0
        for seg in line:
            style = seg.style
            fg = rgb(style.color if style else None, default_fg)
            bg = rgb(style.bgcolor if style else None, default_bg)
            if style is not None and style.reverse:
                fg, bg = bg, fg
            if style is not None and style.dim:
                fg = tuple((a + b) // 2 for a, b in zip(fg, bg))
            font = fonts[bool(style and style.bold)]
            for char in seg.text:
                x, y = col * cw, row * ch
                draw.rectangle([x, y, x + cw - 1, y + ch - 1], fill=bg)
                if char == "\u2580":  # upper half block: exact halves, no font gaps
                    draw.rectangle([x, y, x + cw - 1, y + ch // 2 - 1], fill=fg)
                elif char == "\u2584":
                    draw.rectangle([x, y + ch // 2, x + cw - 1, y + ch - 1], fill=fg)
                elif char == "\u2588":
                    draw.rectangle([x, y, x + cw - 1, y + ch - 1], fill=fg)
                elif char != " ":
                    draw.text((x, y + 1), char, font=font, fill=fg)
                col += 1
    image.save(path)


async def settle(app, pilot) -> None:
    for _ in range(3):
        await app.workers.wait_for_complete()
        await pilot.pause()


async def capture(env: str, seed: int, steps_before: int, size: tuple[int, int], stem: str,
                  override_stem: str | None = None) -> None:
    from console.app import EpisodeThread, OperatorApp
    from sessions.setup import open_episode, planner_params

    params = planner_params("pomdp")
    thread = EpisodeThread()
    episode = thread.call(open_episode, env=env, source="dirty-behind-clean", planner="pomdp",
                          params=params, seed=seed, steps=10)
    shown = {k: getattr(episode.planner, k) for k in ("horizon", "width", "particles")}
    app = OperatorApp(episode, planner="pomdp", params={**shown, **params}, thread=thread)
    async with app.run_test(size=size) as pilot:
        await settle(app, pilot)
        for _ in range(steps_before):
            await pilot.press("a")
            await settle(app, pilot)
        if stem:
            app.save_screenshot(f"{stem}.svg", str(HERE))
            draw_png(screen_lines(app), HERE / f"{stem}.png")
        if override_stem:
            await pilot.press("o")
            await settle(app, pilot)
            draw_png(screen_lines(app), HERE / f"{override_stem}.png")
    thread.release(episode)
    thread.shutdown()


def web_screenshot(out: Path, console_args: list[str], keys: list[str], wait: str | None,
                   size: tuple[int, int], url: str | None = None) -> str:
    """The web console in headless Chromium, once it is ready (and after `keys`), as a PNG;
    returns the text the page's terminal was sent."""
    import sys
    import tempfile
    import time

    if str(HERE.parent) not in sys.path:  # the repository's tests/browser.py, from any folder
        sys.path.insert(0, str(HERE.parent))
    from tests.browser import Browser, TerminalPage, WebConsole, find_chromium

    server = None
    try:
        if url is None:
            server = WebConsole(console_args, Path(tempfile.mkdtemp(prefix="dishbot-web-")))
            server.wait_until_serving()
            url = server.url
        with Browser(find_chromium(), width=size[0], height=size[1]) as browser:
            page = TerminalPage(browser, url)
            page.wait_until_ready()
            mark = 0
            for key in keys:
                mark = len(page.text())
                page.key(key)
                page.wait_for_text(r"\S", after=mark, timeout_s=60)  # the console answered
                time.sleep(1.0)
            if wait:
                page.wait_for_text(wait, after=mark)
                time.sleep(1.0)  # painted on the page's next frame
            browser.screenshot(out)
            return page.text()
    finally:
        if server is not None:
            server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="drake", choices=("simulated", "drake"))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--steps-before", type=int, default=1)
    parser.add_argument("--web", action="store_true", help="a screenshot of the web console instead")
    parser.add_argument("-o", "--output", default="web-console.png", help="--web: the PNG to write")
    parser.add_argument("--keys", default="", help="--web: keys to type first, comma-separated (ctrl+c too)")
    parser.add_argument("--wait", default=None, help="--web: a regular expression to wait for before the shot")
    parser.add_argument("--size", default="1200x800", help="--web: the browser's size, WIDTHxHEIGHT")
    parser.add_argument("--url", default=None, help="--web: a console already served there")
    parser.add_argument("console_args", nargs=argparse.REMAINDER,
                        help="--web: after --, the arguments of `dishbot console`")
    args = parser.parse_args()
    if args.web:
        width, _, height = args.size.partition("x")
        rest = args.console_args[1:] if args.console_args[:1] == ["--"] else args.console_args
        web_screenshot(Path(args.output), rest, [k for k in args.keys.split(",") if k], args.wait,
                       (int(width), int(height)), args.url)
        print(f"wrote {args.output}")
        return
    asyncio.run(capture(args.env, args.seed, args.steps_before, (120, 40), "console", "console-override"))
    asyncio.run(capture(args.env, args.seed, args.steps_before, (80, 24), "console-80x24"))
    print(f"wrote {HERE / 'console.svg'}, {HERE / 'console.png'}, console-override.png and the 80x24 versions")


if __name__ == "__main__":
    main()
