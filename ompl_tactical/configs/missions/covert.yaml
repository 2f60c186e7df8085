# Covert: mission 5's kappa plus mu4 x the visibility prior (issue 16): per metre, the cost also
# grows by mu4 x the probability that an observer of the threat model (`exposure.threat`,
# uniform by default; vantage for observation posts on key terrain) sees the vehicle there.
name: covert
planner:
  mu1: 1.00
  mu2: 0.90
  mu3: 0.70
  mu4: 3.0
