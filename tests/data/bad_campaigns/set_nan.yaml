# expect: rig.motor.stroke_mm = nan: must be a finite number
# args: --set rig.motor.stroke_mm=.nan
# starts: --set rig.motor.stroke_mm=.nan:
name: bad
steps:
  - {name: s, procedure: fake}
