# Paper, Sec. VI-A, first simulation (Fig. 3): m = 8, full 6-DoF task, cables fixed in the
# payload frame (eq. 29), tensions in [0.1, 10] N.
#
# The paper does not give its trajectory. This one moves every payload DoF at once,
# q_k(t) = A_k s(t) sin(2 pi t / T_k + phase_k) with a C^2 ramp s(t) in and out (see
# rcdpr_env.sim.references.SmoothTrajectory6D). Amplitude and periods are chosen so that the
# lambda = 0 tensions go negative while the tension distribution stays feasible (Fig. 3i).
scenario:
  system: paper_sim
  duration: 30.0
  reference:
    kind: trajectory6d
    center: [0.0, 0.0, 1.0]
    amplitude_pos: [0.8, 0.8, 0.6]          # m
    amplitude_rpy: [0.4189, 0.4189, 0.5236] # rad: 24, 24, 30 degrees
    period: [4.0, 4.5, 5.0, 4.0, 4.5, 5.0]  # s
    duration: 30.0
    ramp_time: 3.0
  internal_motion: {kind: fixed_in_payload}
