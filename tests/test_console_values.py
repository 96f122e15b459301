"""What the console says a proposal is worth: the plan panel, the log and the override list
show the same value for the same proposal (one source: the decision's root action values,
`Episode.action_values()`), with its standard error and what it means (the look-ahead's
reward, the penalty per dirty object left, FINISH now); FINISH nodes of the policy graph show
no observation edges (in the console's tree, `render_text` and `to_dot`); a negative total
reward draws as bars hanging below zero, in red (at 80x24 and 160x45)."""

from __future__ import annotations

import re

from console.app import OperatorApp
from console.widgets.override import OverrideDialog
from console.widgets.plan import node_edges, value_text
from console.widgets.reward import GAIN, LOSS, bar_cells
from sessions.setup import open_episode

from tests.helpers import run_async
from tests.test_console_small import screen_rows, settle

SIZES = [(80, 24), (160, 45)]


def make_app(world: str = "worked-example", planner: str = "pomdp", seed: int = 0):
    episode = open_episode(env="simulated", source=world, planner=planner, params={}, seed=seed, steps=10)
    return OperatorApp(episode, planner=planner, params={}), episode


def head_text(app) -> str:
    return str(app.query_one("#plan-head").render())


def proposal_line(dialog: OverrideDialog) -> str:
    from tests.test_console_safety import plain

    options = dialog.query_one("#override-list")
    return plain(options.get_option_at_index(options.highlighted).prompt)


@run_async
async def test_the_plan_panel_and_the_override_list_show_the_same_value():
    app, episode = make_app()
    async with app.run_test(size=SIZES[0]) as pilot:
        await settle(app, pilot)
        proposal = str(app.decision.action)
        value, se = app.values[proposal]
        shown = value_text(value, se)
        assert app.values == episode.action_values()  # the decision's root action values
        assert f"(value {shown}," in app.query_one("#log").lines_text[-1]
        finish = app.values["FINISH"][0]
        penalty = f"{episode.world.rewards.dirty_left:+g}"
        for size in SIZES:  # one plan, both sizes
            await pilot.resize_terminal(*size)
            await settle(app, pilot)
            head = head_text(app)
            assert f"value {shown}" in head
            # what the value means: the look-ahead's reward, its penalty, FINISH now to compare
            assert "reward" in head and penalty in head, head
            assert re.search(rf"FINISH( now)?:? {re.escape(f'{finish:+.2f}')}", head), head
            await pilot.press("o")
            await settle(app, pilot)
            dialog = app.screen
            assert isinstance(dialog, OverrideDialog)
            line = proposal_line(dialog)
            assert line.startswith(proposal) and shown in line and line.endswith("<-"), line
            by_action = {c.action: c for c in dialog.choices}
            assert (by_action[proposal].value, by_action[proposal].value_se) == (value, se)
            assert by_action["FINISH"].value == finish
            await pilot.press("escape")
            await settle(app, pilot)


@run_async
async def test_standard_errors_and_values_within_noise():
    """A planner that gives (value, standard error): both places show `v ± se`, and an action
    the planner cannot tell from the proposal is marked `=` in the list."""
    app, episode = make_app()
    estimates = {"FINISH": (-2.50, 0.02), "LIFT:front": (-1.20, 0.05), "LIFT:back": (-1.26, 0.04),
                 "WASH:front": (-4.00, 0.10), "WASH:back": (-3.00, 0.10)}
    planner = episode.planner
    real = planner.action_values

    def with_errors():
        return {a: estimates[str(a)] for a in real()}

    planner.action_values = with_errors
    async with app.run_test(size=SIZES[0]) as pilot:
        await settle(app, pilot)
        assert str(app.decision.action) == "LIFT:front"
        for size in SIZES:
            await pilot.resize_terminal(*size)
            await settle(app, pilot)
            assert "value -1.20 ± 0.05" in head_text(app)
            await pilot.press("o")
            await settle(app, pilot)
            by_action = {c.action: c for c in app.screen.choices}
            assert by_action["LIFT:back"].as_good  # 0.06 apart, 2 s.e. of the difference is 0.13
            assert not by_action["WASH:back"].as_good and not by_action["FINISH"].as_good
            assert "-1.20 ± 0.05" in proposal_line(app.screen)
            rows = "\n".join(screen_rows(app))
            back = next(r for r in rows.splitlines() if "LIFT:back" in r)
            assert re.search(r"-1\.26 ± 0\.04(\s+\S+){3}\s+=\s", back), back  # the mark after the numbers
            await pilot.press("escape")
            await settle(app, pilot)


def test_episode_action_values_take_floats_and_pairs():
    episode = open_episode(env="simulated", source="worked-example", planner="pomdp", params={}, seed=0, steps=10)
    episode.plan()
    values = episode.action_values()
    assert values and all(isinstance(v, tuple) and len(v) == 2 for v in values.values())
    real = {a: (v[0] if isinstance(v, tuple) else v) for a, v in episode.planner.action_values().items()}
    episode.planner.action_values = lambda: {a: (v, 0.25) for a, v in real.items()}
    assert all(se == 0.25 for _, se in episode.action_values().values())
    episode.planner.action_values = lambda: {a: float(v) for a, v in real.items()}
    assert all(se is None for _, se in episode.action_values().values())


def finish_nodes(graph: dict) -> list[dict]:
    return [n for n in graph["nodes"] if n["action"] == "FINISH" and (n.get("visit_prob") or 0) > 0]


@run_async
async def test_finish_nodes_show_no_observation_edges():
    app, episode = make_app()
    async with app.run_test(size=(160, 45)) as pilot:
        await settle(app, pilot)
        graph = app.decision.graph
        data = graph.to_json()
        finishes = finish_nodes(data)
        # the worked example's plan has FINISH nodes whose edge table the graph keeps
        assert finishes and any(n["edges"] for n in finishes)
        assert all(node_edges(n) == [] for n in finishes)
        panel = app.query_one("#plan")
        tree = panel.query_one("#plan-tree")

        def walk(node):
            yield node
            for child in node.children:
                yield from walk(child)

        for node in list(walk(tree.root)):  # everything expanded
            node.expand()
            panel._fill(node)
        await pilot.pause()
        seen = 0
        for node in walk(tree.root):
            target = panel._graph.get(node.data)
            if target is not None and target["action"] == "FINISH":
                seen += 1
                labels = [str(c.label) for c in node.children]
                assert all(label == "belief at this node" for label in labels), labels
        assert seen
        text, dot = graph.render_text(), graph.to_dot()
        for n in finishes:
            assert not re.search(rf'"{re.escape(n["id"])}" ->', dot), n["id"]
            block = text.split(f"[{n['id']}]")[1].split("\n  [")[0]
            assert "->" not in block and "FINISH ends the episode" in block


def test_render_text_and_dot_draw_no_node_only_a_finish_leads_to():
    """A graph whose root is FINISH: nothing after it is drawn (its edges are never followed)."""
    import numpy as np

    from planning.policy_graph import PolicyGraph
    from planning.pomdp import CupsPOMDP
    from planning.world import load_world

    model = CupsPOMDP(load_world("worked-example"))
    finish = next(a for a in range(model.n_actions) if str(model.action(a)) == "FINISH")
    lift = next(a for a in range(model.n_actions) if str(model.action(a)).startswith("LIFT"))
    actions = np.array([[finish, lift], [lift, lift]])
    graph = PolicyGraph(model, actions, np.zeros((1, 2, model.n_obs), dtype=np.int64))
    assert "->" not in graph.to_dot() and '"1.0"' not in graph.to_dot()
    text = graph.render_text()
    assert "[0.0] FINISH" in text and "[1.0]" not in text and "FINISH ends the episode" in text
    graph.actions[0, 0] = lift  # the same graph with a LIFT at the root draws its edges
    assert graph.to_dot().count("->") == model.n_obs and "[1.0]" in graph.render_text()


def test_reward_bars_hang_below_zero_for_a_loss():
    loss = bar_cells([-0.5], 9, 3)
    cells = [cell for row in loss for cell in row if cell[1] is not None]
    assert cells and {colour for _, colour in cells} == {LOSS}
    assert loss[0][0] == ("█", LOSS)  # hangs from the top: zero is above it
    mixed = bar_cells([5.0, 4.5, -2.0], 9, 6)
    colours = {(r, c): cell[1] for r, row in enumerate(mixed) for c, cell in enumerate(row)}
    gains = [r for (r, c), colour in colours.items() if colour == GAIN]
    losses = [r for (r, c), colour in colours.items() if colour == LOSS]
    assert gains and losses and max(gains) < min(losses)  # gains above the zero line, losses below
    assert all(colour is None for (r, c), colour in colours.items() if c >= 9)
    assert bar_cells([], 5, 3) == [[(" ", None)] * 5] * 3


@run_async
async def test_a_negative_total_reward_draws_red_below_zero():
    app, episode = make_app()
    async with app.run_test(size=SIZES[0]) as pilot:
        await settle(app, pilot)
        assert str(app.decision.action).startswith("LIFT")  # costs 0.5
        await pilot.press("a")
        await settle(app, pilot)
        assert app.records[-1].total_reward < 0
        for size in SIZES:
            await pilot.resize_terminal(*size)
            await settle(app, pilot)
            bars = app.query_one("#reward-bars")
            rows = bar_cells(bars.values, bars.size.width, bars.size.height)
            colours = {cell[1] for row in rows for cell in row} - {None}
            assert colours == {LOSS} and bars.size.height >= 2
            label = str(app.query_one("#reward-label").render())
            assert f"total {app.records[-1].total_reward:+.2f}" in label


def test_the_values_shown_are_recorded_with_the_step(tmp_path):
    """The session log holds the root action values the operator saw for a decision (and none
    for a decision nobody asked values of)."""
    from sessions.reader import read_session

    path = tmp_path / "s.mcap"
    episode = open_episode(env="simulated", source="worked-example", planner="pomdp", params={}, seed=0, steps=10,
                           record=str(path))
    with episode:
        episode.plan()
        shown = episode.action_values()
        episode.step()
        episode.plan()
        episode.step()
    steps = read_session(path).steps
    assert steps[0].decision["action_values"] == {a: [v, se] for a, (v, se) in shown.items()}
    assert "action_values" not in steps[1].decision
