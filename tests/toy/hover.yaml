# A toy task for the task-seam test (tests/test_toy_task.py): every setting not given here
# comes from configs/tasks/defaults.yaml.
task:
  num_drones: 4
  reference:
    bob: 0.1          # m, largest vertical amplitude
    period: 4.0       # s
  reward_weights:
    alive: 1.0
    tension_balance: 1.0
    formation: 0.1
    tracking: 0.05
