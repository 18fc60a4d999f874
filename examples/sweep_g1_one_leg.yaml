# leglab sweep g1-one-leg --grid examples/sweep_g1_one_leg.yaml --out runs/sweep_g1_one_leg
# A reduced version of the RoboCup one-leg thesis's hyperparameter study (its table 4.5): SAC learning rate x
# gamma (3 x 2 = 6 cells, the network and batch of table 4.1), with episode length as the metric (the thesis's main
# metric), one seed each, 200 000 agent steps per trial: 1.2 M agent steps, far beyond a 2-core budget (about 50
# SAC steps/s per core here: ~7 core-hours; started in session 20, resumable with --resume). Table 4.6's batch
# sizes are one more axis:
# train.batch_size: [256, 512, 1028].
#
# The trials are RLlib SAC runs (the sweep command's backend): the SB3-only keys under `sac:` (gSDE, the
# initial entropy coefficient) do not apply, and RLlib does not advance the curriculum's clock, so a curriculum
# set here keeps its `reference_share_start`. Uncomment the curriculum sets to sweep with QP-state starts.
# The full thesis grid adds the reward multipliers of its table 4.4 (env.model.reward.foot_height: 5, 15, 20;
# com_distance: 10, 20 on the Nao, scaled by 0.4 for the G1's stance; torso_upright: 0.5, 1, 2) and the network
# sizes of table 4.6 (train.net_arch: [256, 256], [512, 512], [256, 256, 256]).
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
checkpoint_every_iterations: 20
keep_checkpoints: 2
