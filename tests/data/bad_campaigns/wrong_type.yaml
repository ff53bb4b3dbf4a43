# expect: rig.motor.stroke_mm = 'thirty': expected a number, got a string
# line: 6
name: bad
rig:
  motor:
    stroke_mm: thirty
steps:
  - {name: s, procedure: fake}
