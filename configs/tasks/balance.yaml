# Balance: m = 8 drones carry the payload along a random smooth 6-DoF trajectory (new
# amplitudes, periods and phases every episode); the agents are rewarded above all for
# keeping the cable tensions near the middle of their range.
task:
  system: default
  control_ticks_per_step: 5        # env step = 5 control ticks = 0.05 s (20 Hz)
  max_rate: 0.5                    # rad/s of cable rotation at |action| = 1
  action_frame: payload            # zero action = cables fixed in the payload frame (eq. 29)
  action_time_constant: 0.15       # s, 2nd-order smoothing of the commanded rates
  neighbours: 2
  reference:
    amplitude_pos: [0.4, 0.4, 0.3]     # m, maximum; each episode draws 30-100 %
    amplitude_rpy_deg: [12, 12, 15]
    period_range: [5.0, 10.0]          # s
    ramp_time: 2.0
  goal: {}
  reward_weights:
    alive: 1.0
    tension_balance: 2.0
    tension_margin: 1.0
    formation: 0.05
    separation: 0.5
    cable_clearance: 0.5
    tracking: 0.05
    smoothness: 0.05
