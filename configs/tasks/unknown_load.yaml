# Unknown load: balance's trajectories and rewards with the payload drawn per episode and
# unknown to the controller (it plans with the nominal 1 kg box, centre of mass at its
# centre). The ranges are where eq. (29) loses its load often and the shape oracle almost
# never (docs/learning.md, robust transport); larger ones are refused.
task:
  extends: balance
  reward_weights:
    termination: 400.0               # an early end costs one alive bonus per step of an episode:
                                     # at 50 ending early paid after a fault (docs/learning.md)
  randomize:
    payload_mass: 0.2        # relative: 0.8-1.2 kg
    payload_com: 0.0125      # m, each axis (clipped into the box)
    payload_inertia: 0.3     # relative
