# rtahs campaign campaigns/examples/large_study.yaml --executor dask   (make bench times it)
# A large parametric study: 10,000 free-vibration runs of 10 s, 10 target masses x 10 damping
# ratios x 10 frequencies x 10 replicates, each keeping its metrics only (store: metrics: no time
# series on disk, ~5 kB a run). What a lab fans out on Dask when one machine is not enough; the
# client holds one run.json record per run in flight and the metrics table, never the records.
name: large_study
description: 10,000 short free-vibration runs over target mass, damping and frequency, metrics only
seed: 2021
steps:
  - name: free_vibration
    procedure: free_vibration
    params: {duration_s: 10.0, initial_displacement_mm: 5.0}
    store: metrics
    grid:
      product:
        mass_kg: [15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0]
        damping_pct: [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0]
        frequency_hz: [2.5, 2.75, 3.0, 3.25, 3.5, 3.75, 4.0, 4.25, 4.5, 4.75]
    replicates: 10
