# Paper demonstration: the front clean cup hides the back cup's green patch from the camera;
# lifting the front cup reveals it.
name: dirty-behind-clean
description: "a clean cup in front hides the dirt of the cup behind it"
seed: 0
objects:
  - {name: front, kind: cup, x: 0.62, y: 0.0, dirty: false}
  - {name: back, kind: cup, x: 0.5, y: 0.0, dirty: true}
