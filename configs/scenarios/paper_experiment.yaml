# Paper, Sec. VI-B (Fig. 6): 4 quadrotors, 0.5 kg box, x-y task, tensions in [0.1, 5] N,
# the payload teleoperated by a joypad read at 20 Hz. Here the pilot is scripted: velocity
# commands (m/s) held over time windows, then smoothed into a C^2 reference.
scenario:
  system: paper_experiment
  duration: 24.0
  reference:
    kind: joypad
    initial_position: [0.0, 0.0, 1.0]
    rate_hz: 20.0
    delay: 0.1
    max_speed: 0.4
    max_accel: 0.8
    time_constant: 0.4
    segments:                 # [t_start, t_end, vx, vy, vz]
      - [1.0, 5.0, 0.3, 0.0, 0.0]
      - [6.0, 10.0, 0.0, 0.3, 0.0]
      - [11.0, 15.0, -0.3, -0.15, 0.0]
      - [16.0, 20.0, 0.0, -0.2, 0.0]
  internal_motion: {kind: fixed_in_payload}
