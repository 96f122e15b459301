# Like the paper's robot-experiment scene 1 (cups only).
name: robot-1
description: "robot scene 1: two dirty and two clean cups, one dirty cup behind a clean one"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.62, y: -0.12, dirty: false}
  - {name: cup2, kind: cup, x: 0.5, y: -0.12, dirty: true}
  - {name: cup3, kind: cup, x: 0.62, y: 0.1, dirty: true}
  - {name: cup4, kind: cup, x: 0.5, y: 0.14, dirty: false}
