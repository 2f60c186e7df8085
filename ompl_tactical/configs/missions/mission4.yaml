# Mission 4 of the paper's Table I (reported path length 509 m).
name: mission4
planner:
  mu1: 0.50
  mu2: 0.60
  mu3: 0.10
