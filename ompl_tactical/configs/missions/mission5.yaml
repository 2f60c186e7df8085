# Mission 5 of the paper's Table I (reported path length 516 m).
name: mission5
planner:
  mu1: 1.00
  mu2: 0.90
  mu3: 0.70
