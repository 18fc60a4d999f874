# leglab sweep g1-one-leg --grid examples/sweep_g1_one_leg.yaml --out out/sweep_g1_one_leg   # --resume continues
# A reduced version of the RoboCup one-leg thesis's hyperparameter study (its table 4.5): SAC learning rate x
# gamma (3 x 2 = 6 cells, the network and batch of table 4.1), with episode length as the metric (the thesis's main
# metric), one seed each, 200 000 agent steps per trial: 1.2 M agent steps, far beyond a 2-core budget.
# Table 4.6's batch sizes are one more axis:
# train.batch_size: [256, 512, 1028].
#
# The trials are SB3 runs, as the thesis trained (backend: sb3: each Tune trial runs `leglab train g1-one-leg` with
# the cell's keys, so the task's `sac:` keys apply too). Measured in session 22 on the one-leg env, one core each:
# SB3's SAC about 17 agent steps/s (43 on a faster day), RLlib's new-stack SAC about 2-3 (0.34 s per learner update
# at one update per agent step): the RLlib trials of sessions 20-21 would have needed about 19 h each. SB3 trials,
# two at a time on 2 cores: about 13 steps/s each, 4.3 h per trial, the grid about 13 h of both cores.
# A curriculum set here works as in `leglab train` (SB3 advances its clock). Uncomment the curriculum sets to sweep
# with QP-state starts.
# The full thesis grid adds the reward multipliers of its table 4.4 (env.model.reward.foot_height: 5, 15, 20;
# com_distance: 10, 20 on the Nao, scaled by 0.4 for the G1's stance; torso_upright: 0.5, 1, 2) and the network
# sizes of table 4.6 (train.net_arch: [256, 256], [512, 512], [256, 256, 256]).
backend: sb3
search: grid
algorithms: [sac]
seeds: [0]
budget_steps: 200000
metric: rollout/ep_len_mean
sets:
  - train.net_arch=[256, 256]
  - train.batch_size=256
  # - env.curriculum.reference_share_start=0.5
grid:
  train.learning_rate: [0.0003, 0.001, 0.003]
  train.gamma: [0.99, 0.999]
workers: 0
report_every_sec: 60
