# Harder scene for perception (not a built-in; `dishbot bench perception --scenes FILE`):
# cups whose rims touch (1-2 mm apart), side by side and one behind another, so Euclidean
# clustering alone joins them. Small pose variation keeps them touching.
name: touching-cups
description: "three cups side by side with touching rims, and one touching the middle one from behind"
seed: 0
variation: {object_position_m: 0.0005, object_yaw_deg: 10.0}
objects:
  - {name: left, kind: cup, x: 0.62, y: -0.0815, dirty: true}
  - {name: middle, kind: cup, x: 0.62, y: 0.0, dirty: false}
  - {name: right, kind: cup, x: 0.62, y: 0.0815, dirty: false}
  - {name: behind, kind: cup, x: 0.5385, y: 0.0, dirty: true}
