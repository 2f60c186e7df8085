# Preset inside Section II-C's reckless range: mu1 in (1, inf), mu2 in [0, 0.5], mu3 in (0.7, inf).
name: reckless
planner:
  mu1: 2.0
  mu2: 0.2
  mu3: 1.5
