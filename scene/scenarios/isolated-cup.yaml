# One dirty cup alone in the middle of the table: the controller's calibration scene.
name: isolated-cup
description: "one dirty cup alone on the table (grasp calibration)"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.52, y: 0.0, dirty: true}
