# expect: steps.0.rig.specimen.mass_kg.from = 'calibration.mass_kg': 'calibration' is step 1, after this one: a step takes results only from a step before it
# line: 10
# procedures: project
name: bad
steps:
  - name: delay
    procedure: delay_identification
    rig:
      specimen:
        mass_kg: {from: calibration.mass_kg}
  - name: calibration
    procedure: sensor_calibration
