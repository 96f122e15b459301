# Reach-aware grasping: the dirty cup stands 4 mm from four clean cups on its diagonals; every
# grasp candidate's open fingers would hit one of them (known before the arm moves: the cup is
# infeasible, not a failed grasp). Wash the neighbours its reason names ("blocked by ...") and
# it becomes graspable. (Cups straight behind or in front at 4 mm merge into one object in
# perception - the paper's merge rule - so the neighbours stand on the diagonals.)
# Four neighbours, not two: the randomised world moves every object up to 1 cm (scene/
# variation.py), which opened one of two gaps wide enough for a grasp in 3 of seeds 0-5; with
# four, every seed 0-7 tried is boxed in (docs/drake-world.md, "How a grasp is chosen").
name: boxed-in
description: "a dirty cup boxed in by four clean cups (no grasp fits until its blockers are gone)"
seed: 0
objects:
  - {name: target, kind: cup, x: 0.52, y: 0.0, dirty: true}
  - {name: back_left, kind: cup, x: 0.4605, y: -0.0595}
  - {name: back_right, kind: cup, x: 0.4605, y: 0.0595}
  - {name: front_left, kind: cup, x: 0.5795, y: -0.0595}
  - {name: front_right, kind: cup, x: 0.5795, y: 0.0595}
  - {name: free, kind: cup, x: 0.64, y: 0.19, dirty: true}
