"""The ``bha`` command line: parsing, its entry point, the commands that are not stages (compare, trajectory replay, extend, bench) and their output."""
