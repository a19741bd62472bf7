"""The design review: paired comparison with the baseline, the precision and sequential rules, and the review's tables."""
