# What every task shares, unless its own YAML (configs/tasks/<task>.yaml) or the env's
# keyword arguments say otherwise: the one place each of these defaults lives. A task's
# file adds its reference, goal and reward weights (and whatever it changes here).
task:
  system: paper_sim                # configs/systems/NAME.yaml: m = 8 ring, 6-DoF payload task
  system_overrides: []             # dotted key=value overrides of the system (lists add up)
  num_drones: null                 # team size 3..16; null: the system's (8)
  control_ticks_per_step: 5        # env step = 5 control ticks = 0.05 s (20 Hz)
  max_rate: 0.5                    # rad/s of cable rotation at |action| = 1
  action_frame: payload            # zero action = cables fixed in the payload frame (eq. 29)
  action_time_constant: 0.15       # s, 2nd-order smoothing of the commanded rates (>= 2 control_dt)
  action_mode: rate                # rate | offset | polar_rate (env card)
  max_offset: 0.5                  # rad, offset deviation at |action| = 1 (polar_rate: azimuth arc)
  offset_gain: 2.0                 # 1/s, rate = gain x (angle to the target offset), <= 1/step_dt
  neighbours: 2                    # k nearest drones each agent observes
  reference: {}
  goal: {}
  reward_weights: {}
  disturbance: {}                  # what goes wrong in an episode (gusts, a fault): the task's scene reads it
  agent_reward: team               # team | local (each drone's own share)
  termination:
    slack_tension: 0.02            # N: a measured tension below this counts as slack
    slack_time: 0.25               # s of continuous slack before the episode ends
    infeasible_time: 0.25          # s of continuous infeasible tension distribution
    max_position_error: 0.5        # m
    max_rotation_error: 0.8        # rad (about 45 deg)
    min_drone_distance: 0.0        # m; 0 means twice the drone radius
  randomize: {}                    # spreads of payload_mass, payload_com, payload_inertia, cable_length
  wind_force_std: 0.0              # N, Ornstein-Uhlenbeck gusts on drones and payload
  wind_time_constant: 1.0          # s, their correlation time
  observation_noise_std: 0.0       # std of Gaussian noise on the scaled observations
  action_delay_steps: 0            # env steps between an action and its effect
