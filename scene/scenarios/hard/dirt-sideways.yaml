# Harder scene for perception (not a built-in): dirty cups turned so the green patch faces
# sideways (60, 90 degrees) or away (180 degrees): it shows partly, edge-on or not at all.
name: dirt-sideways
description: "dirty cups with the dirt patch turned 60, 90 and 180 degrees from the camera"
seed: 0
objects:
  - {name: turned60, kind: cup, x: 0.6, y: -0.18, yaw_deg: 60, dirty: true}
  - {name: turned90, kind: cup, x: 0.6, y: -0.06, yaw_deg: 90, dirty: true}
  - {name: turned-90, kind: cup, x: 0.6, y: 0.06, yaw_deg: -90, dirty: true}
  - {name: away, kind: cup, x: 0.6, y: 0.18, yaw_deg: 180, dirty: true}
  - {name: clean, kind: cup, x: 0.47, y: 0.0, dirty: false}
