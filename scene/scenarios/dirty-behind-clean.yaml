# Paper demonstration: the front clean cup hides the back cup's green patch from the camera;
# lifting the front cup reveals it. Staged, as the paper's demonstration was: the cups are
# placed within 3 mm and 3 degrees (not the default 1 cm and 10 degrees, with which the
# patch peeks out beside the front cup in about half of the worlds).
name: dirty-behind-clean
description: "a clean cup in front hides the dirt of the cup behind it"
seed: 0
variation: {object_position_m: 0.003, object_yaw_deg: 3.0}
objects:
  - {name: front, kind: cup, x: 0.62, y: 0.0, dirty: false}
  - {name: back, kind: cup, x: 0.5, y: 0.0, dirty: true}
