# expect: steps.1.controller.experimental_mass_kg.from = 'calibrate.mass_kg': no step named 'calibrate'; steps: calibration, cases
# line: 11
# procedures: project
name: bad
steps:
  - name: calibration
    procedure: sensor_calibration
  - name: cases
    procedure: delay_identification
    controller:
      experimental_mass_kg: {from: calibrate.mass_kg}
