"""The study configuration (``configs/study.yaml``): schema, validation and where outputs go.

A study names its scenarios (parameter points with M random-collision realizations each) and,
optionally, a Sobol sensitivity design (uncertain parameters with distributions, N base points,
each replicated R times). It fixes the horizon, step and burn-in of every realization, how the
simulation is chunked and scheduled, and what the analysis reports. One seed drives everything.

Errors are :class:`~pipeline.model.params.ConfigError`: one message with the file, the key and
the rule, raised before anything runs. The schema is :mod:`.schema`, loading and the rules that
need the whole study :mod:`.load`, the seeded draws of a design :mod:`.sampling`. This
``__init__`` imports nothing: the worker imports :mod:`.sampling`, and the code fingerprint must
not hold the schema.
"""
