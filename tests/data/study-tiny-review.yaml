# A tiny design review for the pipeline tests (seconds): two candidates on one air case sampled to
# a precision, and an envelope over a 9-point rpm lattice at two weights on bit.
name: tiny-review
seed: 11
bha: configs/bha.yaml
simulation:
  t_end: 8.0
  dt: 1.0e-4
  burn_in: 2.0
  max_penetration: 2.0e-3
  record_per_scenario: 0
  record_every: 100
execution:
  chunk_size: 32
  scheduler: synchronous
operation:
  exposure: 1.0

analysis:
  confidence: 0.95
  target_half_width: 0.1   # the precision rule's half-width below: one target per study
  bootstrap: 50
  max_failed_fraction: 0.05
candidates:
  baseline: paper-bha
  designs:
    paper-bha: {}
    stabilizer-310: {set: {stabilizer: {diameter: 0.310}}}  # nested: dvc exp run -S reaches it
scenarios:
  replicates: 16
  precision: {half_width: 0.1, max_replicates: 96, batch: 32}
  cases:
    fast: {medium: air, set: {operation: {rpm: 55.0}}}
envelope:
  medium: air
  target: 0.1
  rpm: {low: 40.0, high: 56.0, resolution: 2.0}
  weight_on_bit: [10000.0, 20000.0]
  batch: 16
  max_replicates: 32
  operating_point: {rpm: 45.0, weight_on_bit: 20000.0}
sweeps: {}
grids: {}
audit: null
sensitivity: null
