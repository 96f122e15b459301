# Paper, section 4.2 demonstrations: objects in plain sight; the planner should simply wash both.
name: two-dirty-unoccluded
description: "two dirty cups in plain sight (the paper's first demonstration)"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.52, y: -0.12, dirty: true}
  - {name: cup2, kind: cup, x: 0.52, y: 0.12, dirty: true}
