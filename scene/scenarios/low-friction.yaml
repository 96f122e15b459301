# Issue 11: the paper's first demonstration on friction 0.05 (the least the scenario check
# allows). The cups slip out of the fingers: the hand senses it (fingers run closed), so the
# robot must not believe they are washed; where they went is a fault.
name: low-friction
description: "two dirty cups in plain sight on friction 0.05: slippery grasps"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.52, y: -0.12, dirty: true, friction: 0.05}
  - {name: cup2, kind: cup, x: 0.52, y: 0.12, dirty: true, friction: 0.05}
