# Paper demonstration (fig. grasp_fails): the straws make the second cup hard to grasp;
# cup1 is slightly occluded by the clean cup2 in front of it.
name: straws
description: "a slightly occluded dirty cup next to a dirty cup holding straws"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.5, y: -0.09, dirty: true}
  - {name: cup2, kind: cup, x: 0.62, y: -0.12, dirty: false}
  - {name: straws, kind: cup, x: 0.52, y: 0.12, dirty: true, straws: true}
