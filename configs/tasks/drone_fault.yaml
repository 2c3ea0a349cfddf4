# Drone fault: balance's trajectories and rewards; at a random time a random drone keeps
# only a share of its thrust, and the tension distribution is told its cable's lowered
# upper bound (rcdpr_env/envs/scenes/drone_fault.py). The ranges are where eq. (29) loses its
# load often and the shape oracle almost never (docs/learning.md, robust transport).
task:
  extends: balance
  reward_weights:
    termination: 50.0                # losing the load costs 50: never worth more than trying
  disturbance:                       # [low, high]: drawn per episode
    fault_time: [4.0, 12.0]          # s
    share: [0.02, 0.1]               # of its thrust above hover (and of t_max) the drone keeps
