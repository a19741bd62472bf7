# A tiny design review on rates for the pipeline tests (seconds): two candidates on one air case whose
# onset rates are sampled on rate members, and a rate-target envelope over an 11-point rpm lattice
# at one weight on bit. Its horizons are seconds, not minutes: 2 s sub-windows, rate members to 16 s,
# read down to 8 s and run to 32 and 64 s where a rate has not settled. At this seed the baseline's
# case asks for the longer horizons (tests/test_rate_members.py says what it checks).
name: tiny-rates
seed: 11
bha: configs/bha.yaml
simulation:
  t_end: 8.0
  dt: 1.0e-4
  burn_in: 2.0
  sub_windows: 4
  rate_horizon: 16.0
  min_rate_horizon: 8.0
  max_rate_horizon: 64.0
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
  target_half_width: 0.1
  bootstrap: 50
  max_failed_fraction: 0.05
candidates:
  baseline: paper-bha
  designs:
    paper-bha: {}
    stabilizer-310: {set: {stabilizer: {diameter: 0.310}}}
scenarios:
  replicates: 16
  precision: {relative_half_width: 0.3, max_replicates: 128, batch: 32}
  cases:
    fast: {medium: air, set: {operation: {rpm: 47.0}}}
envelope:
  medium: air
  target: {event: contact, rate_per_hour: 100.0}
  rpm: {low: 42.0, high: 52.0, resolution: 1.0}
  weight_on_bit: [20000.0]
  batch: 16
  max_replicates: 32
  edge_resolution: 1.0
  edge_max_replicates: 128
  rates_only: true
  operating_point: {rpm: 45.0, weight_on_bit: 20000.0}
sweeps: {}
grids: {}
audit: null
sensitivity: null
