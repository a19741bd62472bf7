# A tiny study for the pipeline tests (seconds, not minutes): two scenarios, a 3-parameter
# Sobol design with N = 8. Regenerate nothing: the tests run it.
name: tiny
seed: 7
bha: configs/bha.yaml
simulation:
  t_end: 3.0
  dt: 1.0e-4
  burn_in: 1.0
  max_penetration: 2.0e-3
  record_per_scenario: 1
  record_every: 100
execution:
  chunk_size: 16
  scheduler: synchronous
operation:
  exposure: 1.0

analysis:
  confidence: 0.95
  target_half_width: 0.05
  bootstrap: 50
  max_failed_fraction: 0.01
  sobol_quantities: [r_max, mean_whirl_speed, contacted_after_burn_in]
scenarios:
  replicates: 12
  cases:
    air-50rpm: {medium: air, set: {operation.rpm: 50.0}}
    mud-45rpm: {medium: mud}
# no paper-reproduction sweeps, grids or time-step audit in this study (configs/reproduction.yaml has them)
sweeps: {}
grids: {}
audit: null

sensitivity:
  medium: air
  n: 8
  replicates: 2
  parameters:
    operation.rpm: {distribution: uniform, low: 35.0, high: 70.0}
    collar.length: {distribution: uniform, low: 12.0, high: 25.5}
    excitation.collision_frequency: {distribution: loguniform, low: 0.2, high: 5.0}

# no candidate designs or operating envelope (configs/design-review.yaml has them)
candidates: null
envelope: null
