name: inheritance-handoff
description: "a low camera: C hides A's side, A hides B; once A is gone, C hides B"
seed: 0
variation: {object_position_m: 0.002, object_yaw_deg: 2.0}
camera: {position: [1.0, 0.0, 0.36], target: [0.55, 0.0, 0.03]}
objects:
  - {name: b, kind: cup, x: 0.48, y: 0.0, dirty: true}
  - {name: a, kind: cup, x: 0.575, y: 0.015, dirty: false}
  - {name: c, kind: cup, x: 0.665, y: -0.04, dirty: false}
