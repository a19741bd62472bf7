# Small probabilities: subset simulation on the standard-normal image of the collision sequence
# against brute force. Three scenarios where plain Monte Carlo is affordable (P around 1e-3 to
# 1e-2: a 309 mm stabilizer, collisions every 5 s, 42 rpm) run both ways side by side, and one
# beyond brute force (40 rpm) runs subset simulation with a plain sample that can only bound it.
# The report is reports/rare-events.html (`dvc repro report@rare-events`).
name: rare-events
seed: 20261216
bha: configs/bha.yaml

simulation:
  t_end: 60.0         # s: contact within 40 s after a 20 s start-up, as in configs/design-review.yaml
  dt: 1.0e-4
  burn_in: auto       # rates start where the run is found stationary; the *_after_burn_in window at 20 s
  max_penetration: 2.0e-3
  stepping: adaptive  # off the wall a realization costs about 0.6 ms: brute force is affordable here
  max_step: 5.0e-3
  record_per_scenario: 0
  record_every: 50

execution:
  chunk_size: 1000    # realizations per part: 40,000 per scenario in 40 parts

operation:
  exposure: 1.0       # h: P(event within one hour of drilling) beside each rate per hour

analysis:
  confidence: 0.95
  target_half_width: 0.05
  bootstrap: 200
  max_failed_fraction: 0.01

scenarios:
  # every rare event runs 16 independent repeats (seeds of their own): the estimate is their mean,
  # its interval the wider of their spread and the within-run one. 8 were not enough at 0.2 Hz: the
  # spread of 8 estimates is itself uncertain, and the first 8 there sat 1.9x above the mean of 88
  # other seeds (docs/guide/small-probabilities.md)
  # the plain Monte Carlo reference: 40,000 per scenario resolves P = 1e-3 to a relative
  # half-width of about 30 % (Wilson, 40 events)
  replicates: 40000
  cases:
    ds-309:
      medium: air
      set: {stabilizer.diameter: 0.309}
      rare_event: {event: contact_after_burn_in, p0: 0.1, samples_per_level: 1000, repeats: 16}
    f-0.2:
      medium: air
      set: {excitation.collision_frequency: 0.2}
      rare_event: {event: contact_after_burn_in, p0: 0.1, samples_per_level: 1000, repeats: 16}
    rpm-42:
      medium: air
      set: {operation.rpm: 42.0}
      rare_event: {event: contact_after_burn_in, p0: 0.1, samples_per_level: 1000, repeats: 16}
    rpm-40:
      medium: air
      set: {operation.rpm: 40.0}
      rare_event: {event: contact_after_burn_in, p0: 0.1, samples_per_level: 1000, repeats: 16}

sweeps: {}
grids: {}
audit: null
sensitivity: null
candidates: null
envelope: null
