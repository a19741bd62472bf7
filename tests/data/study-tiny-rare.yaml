# A tiny rare-event study for the pipeline tests (seconds): subset simulation with 100 samples per
# level (3 independent repeats) on a 309 mm stabilizer at 47.4 rpm over 8 s (P about 0.0065), beside 400 plain realizations.
name: tiny-rare
seed: 13
bha: configs/bha.yaml
simulation:
  t_end: 8.0
  dt: 1.0e-4
  burn_in: 2.0
  max_penetration: 2.0e-3
  record_per_scenario: 0
  record_every: 100
execution:
  chunk_size: 50
  scheduler: synchronous
operation:
  exposure: 1.0

analysis:
  confidence: 0.95
  target_half_width: 0.05
  bootstrap: 50
  max_failed_fraction: 0.05
scenarios:
  replicates: 400
  cases:
    ds-309:
      medium: air
      set: {stabilizer.diameter: 0.309, operation.rpm: 47.4}
      rare_event: {event: contact_after_burn_in, p0: 0.1, samples_per_level: 100, max_levels: 6, repeats: 3}
sweeps: {}
grids: {}
audit: null
sensitivity: null
candidates: null
envelope: null
