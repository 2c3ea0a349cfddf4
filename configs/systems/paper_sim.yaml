# Simulation of Masone et al. (IROS 2016): m = 8 quadrotors on a ring of attachments on the
# payload's top face, full 6-DoF payload task.
system:
  payload:
    mass: 1.0
    box_size: [0.40, 0.31, 0.20]
    com: [0.0, 0.0, 0.0]          # inertia omitted: solid box of mass and box_size
  drone:
    mass: 1.0
    inertia: [0.01, 0.01, 0.02]
    radius: 0.12
    max_thrust: 40.0
    max_torque: [2.0, 2.0, 1.0]
  tension: {t_min: 0.1, t_max: 10.0}
  team:
    num_drones: 8
    layout: ring
    attach_scale: 1.0
    cable_length: 1.0
    cable_angle_deg: 60.0
    cable_twist_deg: 10.0
  task_dofs: [x, y, z, roll, pitch, yaw]
  gains:
    # Measured on paper_sim1 at 100 Hz: the prototype's softer 16/8 and 2/0.25 tracked the
    # fast 6-DoF trajectory at 1.4 cm RMS, and a cable at t_min then went slack.
    payload_kp: 64.0
    payload_kd: 16.0
    drone_kp: 25.0
    drone_kd: 10.0
    att_kR: 8.0
    att_kOmega: 0.5
    hover_kp: 100.0
    hover_kd: 20.0
  timing: {physics_dt: 0.001, control_dt: 0.01, integrator: implicitfast}
  drone_controller: geometric
  cable_model: slack
  gravity: 9.81
  initial_position: [0.0, 0.0, 1.0]
  td_relax_weight: 1.0e+4
  drone_yaw: fixed
