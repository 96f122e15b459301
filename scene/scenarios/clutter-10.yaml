# Ten objects close together (issue 11's "10-object clutter"): a dirty cup boxed in by two
# clean ones diagonally behind it, a dirty cup right behind a toy tower, a duck, and cups
# 4-10 mm apart. Some grasps are known infeasible before moving; the hand turns and tilts to
# fit the others.
name: clutter-10
description: "ten objects in clutter: a boxed-in cup, a cup behind a tower, toys"
seed: 0
objects:
  - {name: boxed, kind: cup, x: 0.50, y: -0.10, dirty: true}
  - {name: back_left, kind: cup, x: 0.4405, y: -0.1595}
  - {name: back_right, kind: cup, x: 0.4405, y: -0.0405}
  - {name: behind_tower, kind: cup, x: 0.535, y: -0.015, dirty: true}
  - {name: tower, kind: toy, shape: tower, x: 0.617, y: -0.015}
  - {name: duck, kind: toy, shape: duck, x: 0.63, y: 0.14}
  - {name: cup5, kind: cup, x: 0.53, y: 0.13, dirty: true}
  - {name: cup6, kind: cup, x: 0.40, y: 0.06}
  - {name: cup7, kind: cup, x: 0.42, y: 0.20, dirty: true}
  - {name: cup8, kind: cup, x: 0.67, y: -0.17, dirty: true}
