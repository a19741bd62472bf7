"""The operating envelope: the table of largest safe speeds, the sequential search on the rpm lattice, and the severity curve over it."""
