"""The paper's studies as Monte Carlo studies: critical values where a probability crosses a level, and the verdicts of the paper's claims."""
