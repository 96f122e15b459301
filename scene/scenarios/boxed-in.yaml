# Reach-aware grasping: the dirty cup stands 4 mm from two clean cups diagonally behind it;
# every grasp candidate's open fingers would hit one of them (known before the arm moves: the
# cup is infeasible, not a failed grasp). Wash either neighbour and it becomes graspable.
# (Cups straight behind or in front at 4 mm merge into one object in perception - the
# paper's merge rule - so the neighbours stand on the diagonals.)
name: boxed-in
description: "a dirty cup boxed in by two clean cups (no grasp fits until one is gone)"
seed: 0
objects:
  - {name: target, kind: cup, x: 0.52, y: 0.0, dirty: true}
  - {name: back_left, kind: cup, x: 0.4605, y: -0.0595}
  - {name: back_right, kind: cup, x: 0.4605, y: 0.0595}
  - {name: free, kind: cup, x: 0.62, y: 0.17, dirty: true}
