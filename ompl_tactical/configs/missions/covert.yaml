# Covert: mission 1's cost (length) plus mu4 x the visibility prior (issue 16): per metre, the cost
# also grows by mu4 x the probability that an observer of the threat model (`exposure.threat`,
# uniform by default; vantage for observation posts on key terrain) sees the vehicle there.
# Mission 5's kappa is left out: coasting cover made the paths more exposed to vantage points.
name: covert
planner:
  mu1: 2.00
  mu2: 0.00
  mu3: 2.00
  mu4: 20.0
