# Harder scene for perception (not a built-in; `dishbot bench perception --scenes FILE`):
# cups lying on their sides just behind standing cups, partly hidden by them; one lies
# across the view, one points its rim at the camera.
name: lying-behind-standing
description: "two dirty lying cups, each partly hidden behind a standing clean cup"
seed: 0
objects:
  - {name: front1, kind: cup, x: 0.64, y: -0.1, dirty: false}
  - {name: lying1, kind: cup, x: 0.553, y: -0.17, dirty: true, lying: true, yaw_deg: 90}
  - {name: front2, kind: cup, x: 0.64, y: 0.12, dirty: false}
  - {name: lying2, kind: cup, x: 0.5, y: 0.12, dirty: true, lying: true, yaw_deg: 0}
