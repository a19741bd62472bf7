# The quick profile, the README's main job: the BHA file's first-contact rate per hour at its
# operating point (air-f1), known to +-25 % from rate members read where the hazard has settled,
# beside the same kinds of results as the full study at small sizes (M, N and T small: those
# intervals are wide on purpose; the report's convergence section says how many realizations each
# target needs). What it costs: docs/performance.md, "First run".
name: quick
seed: 20261213
bha: configs/bha.yaml

simulation:
  t_end: 200.0        # s: the full runs of the cases and the sensitivity design
  dt: 1.0e-4
  burn_in: 10.0
  sub_windows: 4      # 50 s sub-windows: the rate members' horizons are whole multiples of four
  # the operating point's rate members run to 1600 s; their rate is read over [800, 1600] s and
  # checked against [400, 800] s; while the two disagree, twice the members, then twice the
  # horizon, up to 3200 s; where most members touch before the late half, the same members are
  # read at 800 or 400 s (docs/guide/rates.md)
  rate_horizon: 1600.0
  min_rate_horizon: 400.0
  max_rate_horizon: 3200.0
  max_penetration: 2.0e-3
  stepping: adaptive
  record_per_scenario: 1
  record_every: 50

execution:
  chunk_size: 64
  scheduler: null
  workers: null

operation:
  exposure: 1.0       # h: P(event within one hour of drilling) beside each rate per hour

analysis:
  confidence: 0.95
  target_half_width: 0.05
  bootstrap: 200
  max_failed_fraction: 0.01
  sobol_quantities: [r_max, contact_time_fraction_after_burn_in, mean_whirl_speed, contacted_after_burn_in]

scenarios:
  replicates: 32
  cases:
    # the BHA file's operating point (45 rpm, 20 kN, f = 1 Hz, in air): besides its full runs, rate
    # members in batches of 64 until the exact 95 % interval of its first-contact rate per hour is
    # within +-25 % of the rate (about 61 onsets), at most 1024
    air-f1: {medium: air, set: {excitation.collision_frequency: 1.0},
             precision: {relative_half_width: 0.25, rate_events: [contact], max_replicates: 1024, batch: 64}}
    air-f5: {medium: air, set: {excitation.collision_frequency: 5.0}}
    mud-f1: {medium: mud, set: {excitation.collision_frequency: 1.0}}

# no paper-reproduction sweeps, grids or time-step audit in this study (configs/reproduction.yaml has them)
sweeps: {}
grids: {}
audit: null

sensitivity:
  medium: air
  n: 16
  replicates: 2
  parameters:
    stabilizer.diameter:          {distribution: uniform, low: 0.306, high: 0.310}
    operation.rpm:                {distribution: uniform, low: 35.0, high: 70.0}
    operation.weight_on_bit:      {distribution: uniform, low: 10000.0, high: 25000.0}
    collar.length:                {distribution: uniform, low: 12.0, high: 25.5}
    collar.eccentricity:          {distribution: truncnormal, mean: 0.0127, sd: 0.003, low: 0.005, high: 0.02}
    contact.friction_coefficient: {distribution: uniform, low: 0.1, high: 0.3}
    excitation.collision_frequency: {distribution: loguniform, low: 0.2, high: 5.0}

# no candidate designs or operating envelope (configs/design-review.yaml has them)
candidates: null
envelope: null
