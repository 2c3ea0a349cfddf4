# Unknown load: balance's trajectories and rewards with the payload drawn per episode and
# unknown to the controller (it plans with the nominal 1 kg box, centre of mass at its
# centre). The ranges are where eq. (29) loses its load often and the shape oracle almost
# never (docs/learning.md, robust transport); larger ones are refused.
task:
  extends: balance
  randomize:
    payload_mass: 0.3        # relative: 0.7-1.3 kg
    payload_com: 0.015       # m, each axis (clipped into the box)
    payload_inertia: 0.3     # relative
