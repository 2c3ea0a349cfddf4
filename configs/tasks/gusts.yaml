# Gusts: balance's rewards on a gentle trajectory under a steady wind, strong, bounded
# discrete gusts (1-cosine pulses) and turbulence on the payload and the drones
# (rcdpr_env/envs/scenes/gusts.py). eq. (29) loses its load in half the episodes; no
# constant shape saves them, a motion that follows the wind does: the oracle, which plays
# the greedy optimiser's motion ahead beside its shapes, keeps every evaluation episode
# whole (docs/learning.md, robust transport). The shipped gusts_mappo keeps 17 of 20.
task:
  extends: balance
  reward_weights:
    termination: 400.0               # an early end costs one alive bonus per step of an episode:
                                     # at 50 ending early paid after a fault (docs/learning.md)
  wind_force_std: 0.3                # N, turbulence (Ornstein-Uhlenbeck) on every body
  wind_time_constant: 1.0            # s
  reference:                         # formation's gentle trajectory: the wind is the task
    amplitude_pos: [0.2, 0.2, 0.1]
    amplitude_rpy_deg: [4, 4, 6]
    period_range: [8.0, 14.0]
  disturbance:                       # [low, high]: drawn per episode (per gust); a number: fixed
    steady: [2.0, 4.0]               # N on the payload, horizontal, random heading
    count: [2, 4]                    # gusts per episode
    peak_force: [2.0, 4.0]           # N on the payload
    duration: [1.0, 3.0]             # s
    vertical: [-0.3, 0.3]            # vertical share of the direction
    drone_fraction: [0.3, 0.5]       # force on each drone, as a share of the payload's
    window: [2.0, 17.0]              # s, when a gust may start (after the 2 s ramp)
