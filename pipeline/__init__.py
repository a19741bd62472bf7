"""Monte Carlo uncertainty quantification of the lateral vibration of a drill collar between two
stabilizers with random stabilizer-wall collisions (the model of docs/model.md and the paper, docs/paper.md)."""

__version__ = "0.1.0"
