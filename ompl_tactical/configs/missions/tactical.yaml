# Preset inside Section II-C's tactical range: mu1 in (0, 1), mu2 in (0.5, 1], mu3 in (0, 0.7).
name: tactical
planner:
  mu1: 0.5
  mu2: 0.8
  mu3: 0.3
