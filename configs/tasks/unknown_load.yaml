# Unknown load: balance's trajectories and rewards with the payload drawn per episode and
# unknown to the controller (it plans with the nominal 1 kg box, centre of mass at its
# centre). The ranges are where eq. (29) loses its load often and the shape oracle never
# did (docs/learning.md, robust transport); larger ones are refused.
task:
  extends: balance
  # A controller setting of this task: payload attitude gains 4x (kp) and 2x (kd) the
  # paper's, so that an offset centre of mass does not tilt the payload into an
  # infeasible tension distribution within the first second (a transient no motion chosen
  # after it can undo); what is left is a matter of the team's shape all episode long.
  system_overrides:
    - "gains.payload_kp=[64, 64, 64, 256, 256, 256]"
    - "gains.payload_kd=[16, 16, 16, 32, 32, 32]"
  reward_weights:
    termination: 400.0               # an early end costs one alive bonus per step of an episode:
                                     # at 50 ending early paid after a fault (docs/learning.md)
  randomize:
    payload_mass: 0.2        # relative: 0.8-1.2 kg
    payload_com: 0.065       # m, each axis (clipped into the box)
    payload_inertia: 0.3     # relative
