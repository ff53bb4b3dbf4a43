# expect: steps.1.controller.experimental_mass_g: no such field of controller to take calibration.mass_kg into
# line: 11
# procedures: project
name: bad
steps:
  - name: calibration
    procedure: sensor_calibration
  - name: cases
    procedure: delay_identification
    controller:
      experimental_mass_g: {from: calibration.mass_kg}
