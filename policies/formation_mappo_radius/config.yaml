# MAPPO's actor (policies/formation_mappo) plus radius feedback on its polar channel:
# a_i = clip(mappo(o_i) + clip(-2.0 * o_i[23], -1, 1), -1, 1), o_i[23] the team's radius
# error r - r* (m). Made by hand, not trained: model.npz is the linear policy W (2 x 36)
# whose only nonzero weight is W[1, 23] = -2.0, the gain of {0, 1, 1.5, 2, 2.5, 3, 4} with
# the highest episode reward on the tuning seeds 10000-10009 (docs/learning.md); the
# start of configs/train/formation_ars_mappo.yaml's search.
train:
  task: formation
  mode: shared
  algo: ars
  residual: policies/formation_mappo
  env:
    action_mode: offset
    max_offset: 0.8
