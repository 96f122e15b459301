# Like the paper's robot-experiment scene 2 (cups only).
name: robot-2
description: "robot scene 2: three dirty and two clean cups in two rows"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.62, y: -0.17, dirty: true}
  - {name: cup2, kind: cup, x: 0.62, y: 0.0, dirty: false}
  - {name: cup3, kind: cup, x: 0.62, y: 0.17, dirty: true}
  - {name: cup4, kind: cup, x: 0.5, y: -0.04, dirty: true}
  - {name: cup5, kind: cup, x: 0.5, y: 0.1, dirty: false}
