# expect: steps.1.controller.experimental_mass_kg.from = 'calibration.mass_kg': step 'calibration' has 2 runs; a value is taken from a step of one run (no grid, no replicates)
# line: 13
# procedures: project
name: bad
steps:
  - name: calibration
    procedure: sensor_calibration
    grid:
      product: {signal_seed: [1, 2]}
  - name: cases
    procedure: delay_identification
    controller:
      experimental_mass_kg: {from: calibration.mass_kg}
