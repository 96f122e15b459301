# Cups at the corners of the placement box: the far corners need the hand tilted 30 degrees
# (a vertical grasp reaches about 0.68 m from the arm's base). One dirty cup stands beyond the
# far edge, out of every candidate's reach, placed there on purpose (`reachable: false`) to
# show how the robot copes: it knows before moving (its LIFT/WASH are not legal) and never tries.
name: corner-cups
description: "dirty cups at the corners of the workspace, one out of reach"
seed: 0
objects:
  - {name: far_left, kind: cup, x: 0.72, y: -0.25, dirty: true}
  - {name: far_right, kind: cup, x: 0.72, y: 0.25, dirty: true}
  - {name: near_left, kind: cup, x: 0.30, y: -0.25, dirty: true}
  - {name: near_right, kind: cup, x: 0.30, y: 0.25}
  - {name: beyond, kind: cup, x: 0.79, y: 0.16, dirty: true, reachable: false}
