"""Small probabilities: subset simulation, its levels checked against the plain sample, and the rare-event tables."""
