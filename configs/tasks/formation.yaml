# Formation: track a gentle payload trajectory while reaching a commanded formation radius
# (mean horizontal distance of the drones from the payload) that jumps every few seconds.
task:
  reference:
    amplitude_pos: [0.2, 0.2, 0.1]
    amplitude_rpy_deg: [4, 4, 6]
    period_range: [8.0, 14.0]
    ramp_time: 2.0
  goal:
    radius_range: [0.65, 1.0]       # m (resting radius is 1.04 m)
    change_every: 5.0               # s
    changes: 8
    fine_error_scale: null          # m; set (e.g. 0.01): goal[2] = radius error / it
    feasible_targets: true          # raise a target the team cannot hold along the reference
    target_tension_margin: 0.0      # N: the check keeps every tension this far inside its bounds
  reward_weights:
    alive: 3.0                      # eq. 29 (radius error ~0.2 m) still earns > 0 per step
    formation: 1.0                  # the task: −(radius error / 0.1 m)
    termination: 50.0               # an early end never pays more than trying
    tension_balance: 0.2
    tension_margin: 1.0
    separation: 0.5
    cable_clearance: 0.5
    tracking: 0.05
    smoothness: 0.05
