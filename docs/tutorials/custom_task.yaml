# The settings of the tutorial's task (docs/tutorials/custom_task.py): every setting not
# given here comes from configs/tasks/defaults.yaml, the shared defaults.
task:
  num_drones: 6
  reference:
    sway: 0.3         # m, largest lateral amplitude; each episode draws 50-100 % of it
    period: 6.0       # s
  reward_weights:
    alive: 1.0
    tension_balance: 1.0
    tension_margin: 1.0
    formation: 0.1
    separation: 0.5
    tracking: 0.05
