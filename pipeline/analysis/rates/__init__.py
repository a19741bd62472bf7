"""Rates per hour of drilling: the hazard estimates and their tests, the rate tables of a study, and sampling to a rate's precision."""
