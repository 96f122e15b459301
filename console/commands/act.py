"""`dishbot act SCENARIO ACTION...`: run scripted actions in the Drake world."""

from __future__ import annotations

import re

HELP = ("run scripted actions in a Drake scenario, through perception as the console does, and report "
        "the outcomes (e.g. LIFT:obj1 WASH:obj2; the scene's own names work too)")

DESCRIPTION_EPILOG = """\
Objects are named as everywhere in dishbot: by the robot's ids (obj1, obj2, ... in the
order perception first sees them; `dishbot perceive SCENARIO` lists them), or by the
scenario's own names (`dishbot scenes`), which are looked up among the objects tracked at
that moment. A robot id perception gives no object in the first frame is refused before
anything moves (exit 2); an object first seen later is named by the scenario's name.
Each action is executed as in the console: at the centroid perception found."""


def add_arguments(parser) -> None:
    import argparse

    from console.options import SEED, float_in

    NOISE_MM = float_in(0.0, 100.0, unit="mm")
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = DESCRIPTION_EPILOG
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="a built-in scenario name (see `dishbot scenes`) or a YAML file")
    parser.add_argument("actions", nargs="+", metavar="ACTION",
                        help="LIFT:<object>, WASH:<object> or FINISH; <object> is a robot id (obj1) "
                             "or the scenario's name of it")
    parser.add_argument("--seed", type=SEED, default=None, metavar="S",
                        help="random seed, 0..4294967295 (default: the scenario's `seed`)")
    parser.add_argument("--noise-mm", type=NOISE_MM, default=0.0, metavar="MM",
                        help=f"extra random error added to the perceived target point, "
                             f"{NOISE_MM.range_text()} (a uniformly random direction; default: 0)")
    from console.options import add_perception

    add_perception(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--force", action="store_true", help="let --html replace an existing FILE")
    from console.meshcat_cli import add_meshcat_arguments

    add_meshcat_arguments(parser)


ROBOT_ID = re.compile(r"obj[0-9]+")


def parse_actions(texts: list[str], objects: set[str]) -> list[tuple[str, str | None]]:
    """'WASH:obj3' -> ('WASH', 'obj3'); 'FINISH' -> ('FINISH', None). A target is a robot id
    (objN) or one of the scenario's `objects`. Raises UsageError."""
    from planning.errors import UsageError

    out = []
    for t in texts:
        kind, _, target = t.partition(":")
        kind = kind.upper()
        if kind == "FINISH" and not target:
            out.append(("FINISH", None))
            continue
        if kind not in ("LIFT", "WASH") or not target:
            raise UsageError(f"action {t!r}: expected LIFT:<object>, WASH:<object> or FINISH")
        if target not in objects and not ROBOT_ID.fullmatch(target):
            raise UsageError(f"action {t!r}: no object {target!r} in the scenario (a robot id "
                             f"obj1, obj2, ... or one of its objects: {', '.join(sorted(objects))})")
        out.append((kind, target))
    return out


def check_targets(actions: list[tuple[str, str | None]], tracked: list[str], objects: set[str]) -> None:
    """Refuse, before anything moves, an action on a robot id that perception did not give
    any object in the first frame (UsageError, one line naming the id, the ids there are and
    the scenario's names). An object first seen later has no id yet: name it by the
    scenario's name, which is looked up when its action comes."""
    from planning.errors import UsageError
    from sessions.naming import _id_order

    for kind, target in actions:
        if target is None or target in tracked or target in objects:
            continue
        ids = ", ".join(sorted(tracked, key=_id_order)) or "none"
        raise UsageError(f"action '{kind}:{target}': no object {target} here: the robot's ids are "
                         f"{ids} (what perception sees in the first frame); the scenario's names "
                         f"work too: {', '.join(sorted(objects))}")


def resolve(target: str, env) -> str | None:
    """The robot id the target names now: itself if tracked, else the tracked object the
    simulator knows by that name (None: not tracked now)."""
    tracked = set(env.world_model().ids)
    if target in tracked:
        return target
    for tid, name in env.track_truth().items():
        if name == target and tid in tracked:
            return tid
    return None


def run(args) -> int:
    from planning.actions import Action
    from scene.scenario import load_scenario
    from sessions.naming import label, robot_id, truth_label

    from console import meshcat_cli
    from console.options import perception_record
    from planning.safeio import dumps_json

    meshcat_cli.validate_meshcat(args, inputs=(args.scenario, args.perception))
    perception_file = perception_record(args)
    sc = load_scenario(args.scenario)
    seed = sc.seed if args.seed is None else args.seed
    actions = parse_actions(args.actions, {o.name for o in sc.objects})

    from scene.perception.params_file import perception_params
    from sessions.drake_env import DrakeEnvironment

    meshcat = meshcat_cli.start(args, "act")
    # One step more than scripted: only a scripted FINISH ends the episode (and charges the
    # dirty objects left).
    env = DrakeEnvironment(sc, seed, steps=len(actions) + 1, meshcat=meshcat,
                           aim_noise_mm=args.noise_mm,
                           perception_params=perception_params(perception_file) if perception_file else None)
    check_targets(actions, list(env.world_model().ids), {o.name for o in sc.objects})  # before any moves
    world = env.sim
    steps = []
    for kind, target in actions:
        tid = None if target is None else resolve(target, env)
        text = kind if target is None else f"{kind}:{target}"
        if target is not None and tid is None:
            steps.append({"action": text, "target": None, "name": target, "ok": False,
                          "reason": f"{target} is not tracked now", "held": False, "observation": None,
                          "reward": 0.0, "sim_s": 0.0, "wall_s": 0.0, "target_point": None})
        else:
            point = None if tid is None else env.world_model().object(tid).centroid
            result = env.execute(Action(kind, tid))
            infeasible = result.info.get("infeasible")      # known before moving: not executed
            out = result.info.get("outcome") or {"ok": False, "reason": f"infeasible: {infeasible}",
                                                 "held": False, "sim_s": 0.0}
            steps.append({"action": text, "target": tid, "name": env.names.get(tid) if tid else None,
                          "ok": out["ok"], "reason": out["reason"], "held": out["held"],
                          "observation": None if result.observation is None else str(result.observation),
                          "reward": result.reward, "fault": result.info.get("fault"),
                          "infeasible": infeasible, "grasp": result.info.get("grasp"),
                          "hand": result.info.get("hand"),
                          "sim_s": round(out["sim_s"], 3),
                          "wall_s": round(result.info["timing"]["sim_wall_s"], 3),
                          "target_point": None if point is None else [round(float(v), 4) for v in point]})
        if not args.json:
            s = steps[-1]
            shown = kind if target is None else f"{kind}:{label(tid, env.names) if tid else target}"
            obs = f" obs {s['observation']}" if s["observation"] else ""
            g = s.get("grasp") or {}
            grasp = f" [{g['candidate']}]" if "candidate" in g else ""
            print(f"{shown:<24} {'ok    ' if s['ok'] else 'FAILED'} {s['reason']}{grasp}{obs}  reward {s['reward']:+.2f}  "
                  f"({s['sim_s']:.1f} s simulated, {s['wall_s']:.2f} s wall)")
        if env.done:
            break
    objects = [{**t.to_json(), "robot_id": robot_id(t.name, env.names)} for t in world.ground_truth()]
    meshcat_cli.finish(meshcat, world, args, "act")
    if args.json:
        print(dumps_json({"scenario": sc.name, "seed": seed, "steps": steps, "objects": objects,
                          "names": env.names, **({"perception_file": perception_file} if perception_file else {})},
                         indent=2))
    else:
        print("objects:")
        for o in objects:
            p = o["position"]
            state = "" if o["upright"] or o["lying"] else ", fallen over"
            print(f"  {truth_label(o['name'], env.names):<24} {o['location']:<10} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}){state}")
        if perception_file:
            from console.commands.run import perception_line

            print(perception_line(perception_file))
    return meshcat_cli.linger(meshcat, args, "act")

