# expect: controller.experimental_mass_kg: a value {from: <step>.<metric>} belongs in a step's params, rig or controller block, after the step it names
# line: 6
# procedures: project
name: bad
controller:
  experimental_mass_kg: {from: calibration.mass_kg}
steps:
  - name: calibration
    procedure: sensor_calibration
