# A design review: the paper's BHA (configs/bha.yaml) as the baseline against three candidates, a
# 309 and a 310 mm stabilizer and a 19 m span, on the same collision sequences (common random numbers).
# Its first answers are rates per hour of drilling (onsets of wall contact and of sustained backward
# whirl, P(contact within one hour)) after a burn-in that the stationarity tests find, from runs of
# ten minutes; then each candidate's severity curve over 30-60 rpm at 1 rpm with its safe intervals
# and unsafe bands at 10, 20 and 30 kN; the window probabilities stay for reference. The report is reports/design-review.html (`dvc repro report@design-review`);
# docs/guide/design-review.md says how to make one for another BHA.
name: design-review
seed: 20261215
bha: configs/bha.yaml

simulation:
  t_end: 600.0        # s: ten minutes. The rates per hour (analysis/rates.parquet, the report's first
                      # section) need a stationary part; near 44-46 rpm the contact hazard still moves
                      # for 100-200 s after the start-up, and the automatic burn-in must end by T/3, so
                      # 120 s runs answered for their first minutes (docs/guide/rates.md). The window
                      # probabilities (contact within the 580 s after a 20 s start-up) stay for reference
  dt: 1.0e-4          # s, the step near the wall (configs/reproduction.yaml audits it)
  burn_in: auto       # the rates start where the tests find the run stationary; the window of the
                      # *_after_burn_in columns starts at 20 s
  sub_windows: 12     # 50 s sub-windows: the stationarity tests compare them. At 45 rpm and f = 1 Hz
                      # the contact hazard beats with the 4 s period of 1 Hz - 0.75 Hz, so a
                      # sub-window must hold several beats or the beat reads as a trend
  max_penetration: 2.0e-3
  stepping: adaptive
  max_step: 5.0e-3
  record_per_scenario: 0
  record_every: 50

execution:
  chunk_size: 128

analysis:
  confidence: 0.95
  target_half_width: 0.02   # of the window probabilities in the convergence table (for reference)
  bootstrap: 200
  # the paper's BHA in air: law bending, no member failed in the full study
  max_failed_fraction: 0.01

operation:
  exposure: 1.0       # h: P(event within one hour of drilling at a point) beside each rate

candidates:
  # overrides nest (set: {stabilizer: {diameter: ...}}) so that dvc exp run -S reaches them:
  #   dvc exp run -S 'configs/design-review.yaml:candidates.designs.stabilizer-309.set.stabilizer.diameter=0.3095'
  baseline: paper-bha
  designs:
    paper-bha: {}                                    # Table 1/2: D_s = 308 mm, L = 21 m
    stabilizer-309: {set: {stabilizer: {diameter: 0.309}}}  # 1 mm more stabilizer: a close pair
    stabilizer-310: {set: {stabilizer: {diameter: 0.310}}}  # 2 mm more stabilizer, 0.6 mm radial clearance
    span-19: {set: {collar: {length: 19.0}}}          # stabilizers 2 m closer

scenarios:
  replicates: 400     # unused: every case samples to the precision below
  # batches of 64 until the exact 95 % interval of the contact onset rate is within +-25 % of the
  # rate (about 61 onsets: 64 members at the baseline's 8 per hour, about 300 at 1.5 per hour), at
  # most 1024 per candidate and case: a case without a contact stops there, its rate below about
  # 0.02 per hour (170 member-hours)
  precision: {relative_half_width: 0.25, rate_events: [contact], max_replicates: 1024, batch: 64}
  cases:
    operating-point: {medium: air}                   # 45 rpm, 20 kN, f = 1 Hz (the BHA file's)
    # 3 rpm faster: most members touch before the burn-in and stay on the wall, where steps are
    # finest, so +-25 % would take 400-900 members of ten minutes; 128 answer "far above 1 per hour"
    rpm-48:
      medium: air
      set: {operation: {rpm: 48.0}}
      precision: {relative_half_width: 0.25, rate_events: [contact], max_replicates: 128, batch: 64}
    mud:             {medium: mud}

envelope:
  medium: air
  # the severity curve: every lattice speed's first-contact rate per hour after the burn-in, with
  # the rpm bands above one first contact per hour of drilling shaded (no assumption that risk
  # rises with rpm). A point without contacts is safe once its exact upper bound is below 1/h:
  # about 5 member-hours (Bonferroni over the four looks), 34 members of 600 s
  target: {event: contact, rate_per_hour: 1.0}
  rpm: {low: 30.0, high: 60.0, resolution: 1.0}
  weight_on_bit: [10000.0, 20000.0, 30000.0]
  batch: 16           # replicates per look at a lattice point
  max_replicates: 64  # four looks; undecided points are classified by their estimate
  rates_only: true    # a member stops at its first contact after the burn-in: the point's rate needs no more
  operating_point: {rpm: 45.0, weight_on_bit: 20000.0}

sweeps: {}
grids: {}
audit: null
sensitivity: null
