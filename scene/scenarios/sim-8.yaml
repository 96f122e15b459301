# Simulated-dynamics configuration 8 (paper fig. sim_configurations): four dirty and four clean
# cups in two rows; front row x=0.62, back row x=0.5 (12 cm apart: a front cup hides the low dirt patch
# of the cup straight behind it).
name: sim-8
description: "four dirty and four clean cups: dirty pairs front-left and back-right"
seed: 0
objects:
  - {name: cup1, kind: cup, x: 0.62, y: -0.21, dirty: true}
  - {name: cup2, kind: cup, x: 0.62, y: -0.07, dirty: true}
  - {name: cup3, kind: cup, x: 0.62, y: 0.07, dirty: false}
  - {name: cup4, kind: cup, x: 0.62, y: 0.21, dirty: false}
  - {name: cup5, kind: cup, x: 0.5, y: -0.21, dirty: false}
  - {name: cup6, kind: cup, x: 0.5, y: -0.07, dirty: false}
  - {name: cup7, kind: cup, x: 0.5, y: 0.07, dirty: true}
  - {name: cup8, kind: cup, x: 0.5, y: 0.21, dirty: true}
