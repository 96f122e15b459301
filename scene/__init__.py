"""The Drake world: scenarios (scene/scenario.py), the diagram (scene/diagram.py), the
world the planner acts through (scene/world.py: `DrakeWorld`), the top-grasp motion
planning (scene/controllers.py), perception (scene/perception/) and the simulation
benchmark (scene/bench.py). pydrake is imported inside the functions that need it, so
`import scene.scenario` stays light. Frame conventions: docs/drake-world.md."""
