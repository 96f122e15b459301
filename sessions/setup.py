"""Building an episode from a command line or from a session's metadata.

One place decides how a run's seed is split and how environments and planners are made,
so that `dishbot run`, `dishbot replay --verify`, the experiments and the console build the
same episode from the same settings.

Seeds: the run's seed S is split with `numpy.random.SeedSequence(S).spawn(2)` into the
environment's seed and the planner's seed (`planning.seeds.child_seeds`). The environment seed depends
only on S, so two planners run with the same S meet the same world (common random
numbers in the experiments).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from planning.errors import UsageError
from planning.seeds import child_seeds  # noqa: F401  (re-exported: the seed split lives there)

ENVIRONMENTS = ("drake", "simulated")


def planner_params(name: str, horizon: int | None = None, width: int | None = None,
                   particles: int | None = None, workers: int | None = None) -> dict:
    """The parameters recorded for (and passed to) planner `name`.

    Only the parameters the planner takes are kept (make_planner ignores the others), so the
    session's metadata says what was really used.
    """
    from planning.planner import planner_parameters

    accepted = planner_parameters(name)
    given = {"horizon": horizon, "width": width, "particles": particles, "workers": workers}
    return {k: v for k, v in given.items() if v is not None and k in accepted}


def make_planner(name: str, params: dict):
    from planning.planner import make_planner as _make

    return _make(name, **params)


def _model_params(params_file: dict | None):
    """The ModelParams of a --params record (planning.world.read_params), or None."""
    if not params_file:
        return None
    from planning.world import params_from_json

    return params_from_json(params_file["params"], source=f"{params_file.get('path', 'params')} (as recorded)")


def _perception_params(perception_file: dict | None):
    """The PerceptionParams of a --perception record (scene.perception.params_file.read_perception_params),
    or None (the environment's defaults)."""
    if not perception_file:
        return None
    from scene.perception.params_file import perception_params

    return perception_params(perception_file)


def build_simulated(world_source: str | dict, *, seed: int | None, steps: int,
                    params_file: dict | None = None, perception_file: dict | None = None):
    """The paper's simulated dynamics (planning.simulation) on a world model.

    `world_source` is a world-model name/file, or world-model JSON (from a session's meta).
    The world's `episode_steps` is set to `steps` and its `step` to 0; with `params_file`
    (a --params record) its model parameters are the file's.
    Returns (environment, meta fields).
    """
    if perception_file:
        raise UsageError("--perception: the simulated dynamics perceive no camera frames; perception "
                         "parameters are for the Drake world (--env drake)")
    from planning.simulation import SimulatedEnvironment
    from planning.world import WorldModel
    from sessions.naming import load_world_model as load_world

    if isinstance(world_source, dict):
        world = WorldModel.from_json(world_source, source="session /meta.initial_world")
        name = world.name
    else:
        world = load_world(world_source)
        name = str(world_source)
    if steps < 1:
        raise UsageError(f"--steps must be 1 or more (got {steps})")
    world = dataclasses.replace(world, episode_steps=int(steps), step=0)
    seed = 0 if seed is None else seed  # a world model has no seed of its own
    params = _model_params(params_file)
    if params is not None:
        world = dataclasses.replace(world, params=params)
    env_seed, _ = child_seeds(seed)
    env = SimulatedEnvironment(world, env_seed)
    return env, {"env": "simulated", "scenario": None, "world": name,
                 "initial_world": world.to_json(), "seed": int(seed)}


def build_drake(scenario_source: str | dict, *, seed: int | None, steps: int, meshcat=None,
                env_params: dict | None = None, params_file: dict | None = None, world=None,
                perception_file: dict | None = None):
    """The Drake world + perception + tracking (sessions.drake_env.DrakeEnvironment).

    `scenario_source` is a scenario name/file, or the scenario data recorded in a session;
    with `params_file` (a --params record) the tracker's world models carry its parameters,
    with `perception_file` (a --perception record) perception uses its parameters.
    `seed` None means the scenario's own `seed` (its default run seed). `world`: a
    `scene.world.DrakeWorld` of that scenario to reset and reuse instead of building one.
    Returns (environment, meta fields, "seed" among them: the seed used).
    """
    from sessions.drake_env import DrakeEnvironment, load_scenario_source

    scenario, name, data = load_scenario_source(scenario_source)
    if steps < 1:
        raise UsageError(f"--steps must be 1 or more (got {steps})")
    seed = scenario.seed if seed is None else seed
    env_seed, _ = child_seeds(seed)
    extra = dict(env_params or {})
    params = _model_params(params_file)
    if params is not None:
        extra["model_params"] = params
    perception = _perception_params(perception_file)
    if perception is not None:
        extra["perception_params"] = perception
    if world is not None and world.scenario != scenario:
        raise UsageError(f"the Drake world given is of scenario {world.scenario.name!r}, not of {name!r}")
    env = DrakeEnvironment(scenario if world is None else world, env_seed, steps=steps, meshcat=meshcat, **extra)
    sensor = env.sim.sensor
    return env, {"env": "drake", "scenario": name, "world": None, "scenario_data": data,
                 "env_params": dict(env_params or {}),
                 "world_sample": env.sim.sample.to_json(),     # what the seed varied (scene.variation)
                 "sensor": sensor.to_json() if sensor is not None else {"model": "none"},
                 "initial_world": env.world_model().to_json(), "seed": int(seed),
                 # for people (the console's legend and names), not for the robot:
                 "initial_perception": getattr(env, "init_perception", None),
                 "names": dict(getattr(env, "names", {}) or {})}


def build_environment(env: str, source: str | dict, *, seed: int | None, steps: int, meshcat=None,
                      env_params: dict | None = None, params_file: dict | None = None, world=None,
                      perception_file: dict | None = None):
    if env == "simulated":
        return build_simulated(source, seed=seed, steps=steps, params_file=params_file,
                               perception_file=perception_file)
    if env == "drake":
        return build_drake(source, seed=seed, steps=steps, meshcat=meshcat, env_params=env_params,
                           params_file=params_file, world=world, perception_file=perception_file)
    raise UsageError(f"unknown environment {env!r} (choose from {', '.join(ENVIRONMENTS)})")


def open_episode(*, env: str, source: str | dict, planner: str, params: dict, seed: int | None,
                 steps: int, record: str | None = None, meshcat=None, command: str | None = None,
                 env_params: dict | None = None, force: bool = False, inputs=(),
                 params_file: dict | None = None, world=None, perception_file: dict | None = None):
    """An Episode ready to run (and its Recorder, if `record` names a file).

    `world`: a `scene.world.DrakeWorld` of the scenario, reset to the run's world and reused
    (one world serves many episodes; `--env drake` only).

    `seed` None: the scenario's `seed` in the Drake world, 0 for a world model.
    `record` must not exist unless `force`; it is never one of the run's input files
    (`source` when it is a file, the params file, and `inputs`), force or not. The recording
    path is checked before the environment is built, so a bad one costs nothing.

    `params_file`: the record of a --params file (`planning.world.read_params`: path,
    sha256, params); the world model uses its parameters and the session's meta records it
    (`params_file`), so `replay --verify` re-runs with the same parameters.

    `perception_file`: the record of a --perception file
    (`scene.perception.params_file.read_perception_params`: path, sha256, params; Drake only);
    perception uses its parameters and the meta records it (`perception_file`), so a re-run
    perceives as this run did. None: the defaults, and no such key in the meta.
    """
    from planning.safeio import check_output
    from sessions.episode import Episode
    from sessions.recorder import Recorder

    inputs = [*inputs, source if isinstance(source, str) else None, (params_file or {}).get("path"),
              (perception_file or {}).get("path")]
    if record is not None:
        check_output(record, option="--record", force=force, inputs=inputs)
    environment, env_meta = build_environment(env, source, seed=seed, steps=steps, meshcat=meshcat,
                                              env_params=env_params, params_file=params_file, world=world,
                                              perception_file=perception_file)
    the_planner = make_planner(planner, params)
    seed = env_meta.pop("seed")
    meta: dict[str, Any] = {
        **env_meta,
        "seed": int(seed),
        "steps": int(steps),
        "planner": {"name": planner, "params": dict(params)},
        "command": command,
    }
    if params_file:
        meta["params_file"] = dict(params_file)
    if perception_file:
        meta["perception_file"] = dict(perception_file)
    robot_log = getattr(getattr(environment, "sim", None), "robot_log", None)  # the Drake world's
    recorder = Recorder(record, meta, force=force, inputs=inputs, robot_log=robot_log) if record else None
    try:
        return Episode(environment, the_planner, seed=seed, steps=steps, recorder=recorder, meta=meta)
    except BaseException:
        if recorder is not None:
            recorder.discard()  # nothing was recorded: leave no partial file behind
        raise


def episode_from_meta(meta: dict, *, record: str | None = None):
    """A fresh Episode with the settings a session recorded (for `replay --verify`)."""
    if meta["env"] == "simulated":
        source: str | dict = meta.get("initial_world") or meta["world"]
    else:
        source = meta.get("scenario_data") or meta["scenario"]
    return open_episode(env=meta["env"], source=source, planner=meta["planner"]["name"],
                        params=meta["planner"]["params"], seed=meta["seed"], steps=meta["steps"],
                        record=record, env_params=meta.get("env_params") or None,
                        params_file=meta.get("params_file") or None,
                        perception_file=meta.get("perception_file") or None)
