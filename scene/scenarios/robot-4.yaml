# Like the paper's robot-experiment scene 4: cups and three toys (the toys are never dirty).
name: robot-4
description: "robot scene 4: cups and toys"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.62, y: -0.14, dirty: true}
  - {name: cup2, kind: cup, x: 0.5, y: -0.14, dirty: true}
  - {name: cup3, kind: cup, x: 0.62, y: 0.12, dirty: false}
  - {name: block, kind: toy, shape: block, x: 0.5, y: 0.02, yaw_deg: 20}
  - {name: duck, kind: toy, shape: duck, x: 0.64, y: 0.0, yaw_deg: -30}
  - {name: tower, kind: toy, shape: tower, x: 0.48, y: 0.17, yaw_deg: 0}
