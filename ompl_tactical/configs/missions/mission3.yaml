# Mission 3 of the paper's Table I (reported path length 492 m).
name: mission3
planner:
  mu1: 0.10
  mu2: 0.50
  mu3: 0.50
