# Drone fault: balance's rewards on larger and faster random trajectories; at a random
# time a random drone keeps only a share of its thrust, and the tension distribution is
# told its cable's lowered upper bound (rcdpr_env/envs/scenes/drone_fault.py). The ranges
# are where eq. (29) keeps at most 70 % of episodes whole and the shape oracle all of them
# (study seeds 31000-31039; docs/learning.md, robust transport): on balance's trajectories
# eq. (29) keeps 85 %, a 7-drone team leaves the oracle 65 %, a 6-drone one 0 %.
task:
  extends: balance
  reward_weights:
    termination: 400.0               # an early end costs one alive bonus per step of an episode:
                                     # at 50 ending early paid after a fault (docs/learning.md)
  reference:                         # balance's generator, larger and faster
    amplitude_pos: [0.5, 0.5, 0.4]   # m, maximum; each episode draws 30-100 %
    amplitude_rpy_deg: [15, 15, 18]
    period_range: [4.0, 8.0]         # s
    ramp_time: 2.0
  disturbance:                       # [low, high]: drawn per episode
    fault_time: [2.0, 8.0]           # s
    share: [0.02, 0.1]               # of its thrust above hover (and of t_max) the drone keeps
