# Mission 2 of the paper's Table I (reported path length 507 m).
name: mission2
planner:
  mu1: 1.50
  mu2: 0.25
  mu3: 1.00
