# Like the paper's robot-experiment scene 3: the two dirty cups nearest the camera are easy to
# grasp, the two farthest are heavily occluded and hard to grasp.
name: robot-3
description: "robot scene 3: two easy dirty cups in front, two heavily occluded dirty cups behind"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.66, y: -0.1, dirty: true}
  - {name: cup2, kind: cup, x: 0.66, y: 0.1, dirty: true}
  - {name: cup3, kind: cup, x: 0.56, y: -0.12, dirty: false}
  - {name: cup4, kind: cup, x: 0.56, y: 0.12, dirty: false}
  - {name: cup5, kind: cup, x: 0.45, y: -0.1, dirty: true}
  - {name: cup6, kind: cup, x: 0.45, y: 0.1, dirty: true}
