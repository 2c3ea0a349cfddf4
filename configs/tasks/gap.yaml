# Gap: carry the payload along +x through a window narrower than the resting formation
# (half width 0.8-0.95 m against a resting half extent of about 1.13 m): the team must shrink
# to pass and may bloom afterwards (paper, Remark 4). Touching a wall ends the episode.
# Every episode draws the window and the path from the [low, high] ranges below (see
# rcdpr_env/envs/scenes/gap.py); a number instead of a pair is a fixed value.
task:
  system_overrides: ["initial_position=[-1.6, 0.0, 1.0]"]   # start 1.3-1.9 m before the window
  action_frame: world               # zero action = cables held still in the world frame
  reference:                        # [low, high]: drawn per episode; a number: fixed
    x_start: 0.0                    # m, relative to the system's initial position
    x_end: 3.2
    speed: [0.4, 0.6]               # m/s peak along x (minimum-jerk move, 10-15 s)
    start_time: 1.0                 # s at rest before moving
    height: [-0.2, 0.2]             # m, flight-height change on the approach (then held)
    end_y: [-0.3, 0.3]              # m, lateral drift after the window (from its centre line)
    straight: 1.0                   # m, straight along +x within this distance of the window
  goal:
    window_x: [-0.3, 0.3]           # m, world x of the window
    window_y: [-0.3, 0.3]           # m, world y of its centre line (the path shifts to it)
    half_width: [0.8, 0.95]         # m (resting half extent about 1.13 m)
    thickness: 0.1                  # m
  reward_weights:
    alive: 1.0
    formation: 0.5                  # mean excess reach of the drones over the window
    termination: 50.0               # an early end (a wall, a collision) costs 50: ending
                                    # the episode never pays more than trying to pass
    tension_balance: 0.5
    tension_margin: 1.0
    separation: 0.5
    cable_clearance: 0.5
    tracking: 0.05
    smoothness: 0.05
