# Paper, Sec. VI-A, second simulation (Fig. 4): the payload holds its pose while the team
# shrinks (alpha > 0, cables towards vertical) and then blooms (alpha < 0), eq. (30).
scenario:
  system: paper_sim
  duration: 16.0
  reference:
    kind: hold
    position: [0.0, 0.0, 1.0]
  internal_motion:
    kind: shrink_bloom
    ramp: 1.0
    schedule:                 # [t_start, t_end, alpha (rad/s)]
      - [1.0, 7.0, 0.08]
      - [8.0, 14.0, -0.08]
