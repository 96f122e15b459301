"""The Drake world: the fixed layout (scene/layout.py), the camera model (scene/camera.py),
scenarios (scene/scenario.py), the diagram (scene/diagram.py) and the station that holds it
(scene/station.py), the robot's side and the simulator's truth (scene/robot.py,
scene/truth.py), the motion (scene/motion.py), the grasp choice (scene/grasping.py), the world
the planner acts through (scene/world.py: `DrakeWorld`), perception (scene/perception/) and the
benchmarks. pydrake is imported inside the functions that need it, so `import scene.scenario`
stays light. The rooms and what each may import: docs/architecture.md, "Drake world"; frame
conventions: docs/drake-world.md."""
