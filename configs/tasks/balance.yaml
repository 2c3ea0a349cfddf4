# Balance: m = 8 drones carry the payload along a random smooth 6-DoF trajectory (new
# amplitudes, periods and phases every episode); the agents are rewarded above all for
# keeping the cable tensions near the middle of their range.
task:
  reference:
    amplitude_pos: [0.4, 0.4, 0.3]     # m, maximum; each episode draws 30-100 %
    amplitude_rpy_deg: [12, 12, 15]
    period_range: [5.0, 10.0]          # s
    ramp_time: 2.0
  reward_weights:
    alive: 1.0
    tension_balance: 2.0
    tension_margin: 1.0
    formation: 0.05
    separation: 0.5
    cable_clearance: 0.5
    tracking: 0.05
    smoothness: 0.05
