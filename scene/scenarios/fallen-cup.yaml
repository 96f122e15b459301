# Paper demonstration (fig. grasp_failure): a cup resting on its side is much harder to grasp.
name: fallen-cup
description: "a dirty cup lying on its side next to a standing dirty cup and a clean cup"
seed: 0
objects:
  - {name: fallen, kind: cup, x: 0.5, y: -0.16, dirty: true, lying: true, yaw_deg: 90}
  - {name: cup1, kind: cup, x: 0.55, y: 0.14, dirty: true}
  - {name: cup2, kind: cup, x: 0.64, y: -0.02, dirty: false}
