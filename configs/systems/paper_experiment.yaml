# Experiment of Masone et al. (IROS 2016): m = 4 quadrotors at the corners of the payload's
# top face, planar (x, y) payload task, 20 Hz control loop.
system:
  payload:
    mass: 0.5
    box_size: [0.40, 0.31, 0.20]
    com: [0.0, 0.0, 0.0]          # inertia omitted: solid box of mass and box_size
  drone:
    mass: 0.5
    inertia: [0.005, 0.005, 0.01]
    radius: 0.12
    max_thrust: 20.0
    max_torque: [1.0, 1.0, 0.5]
  tension: {t_min: 0.1, t_max: 5.0}
  team:
    num_drones: 4
    layout: corners
    attach_scale: 1.0
    cable_length: 1.0
    cable_angle_deg: 45.0
    cable_twist_deg: 0.0
  task_dofs: [x, y]
  gains:
    payload_kp: 16.0
    payload_kd: 8.0
    drone_kp: 25.0
    drone_kd: 10.0
    att_kR: 1.0                   # half the drone inertia of paper_sim: same attitude bandwidth
    att_kOmega: 0.125
    hover_kp: 100.0
    hover_kd: 20.0
  timing: {physics_dt: 0.001, control_dt: 0.05, integrator: implicitfast}
  drone_controller: geometric
  cable_model: slack
  gravity: 9.81
  initial_position: [0.0, 0.0, 1.0]
  td_relax_weight: 1.0e+4
  drone_yaw: fixed
