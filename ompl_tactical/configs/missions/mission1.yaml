# Mission 1 of the paper's Table I (reported path length 456 m).
name: mission1
planner:
  mu1: 2.00
  mu2: 0.00
  mu3: 2.00
