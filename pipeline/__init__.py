"""Monte Carlo uncertainty quantification of the lateral vibration of a drill collar between two
stabilizers with random stabilizer-wall collisions (the model of MODEL.md and the paper)."""

__version__ = "0.1.0"
