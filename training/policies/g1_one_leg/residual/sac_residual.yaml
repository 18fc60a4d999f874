# Residual SAC on the one-leg QP (issue #18, `--controller residual`): the whole-body QP balances on the left sole
# and holds the right foot 5 cm up; the agent adds up to 10 % of each action joint's effort limit to the QP's
# torques (legs 10 joints), every 20 ms. Trained under the QP report's random torso pushes (10-40 N horizontal,
# 0.1 s, about one per 4 s from 1 s), where the QP alone holds 30 s in 9 of 20 seeds.
#   leglab train g1-one-leg --config training/policies/g1_one_leg/residual/sac_residual.yaml --out DIR
# SAC as the thesis's defaults (table 4.1: [256, 256], lr 3e-4, gamma 0.99, batch 256, automatic entropy), started
# at the zero action with std exp(-3) (SB3's own initialisation, std about 1, tipped the QP over within 2 s in
# every episode of a first try), the actor and the entropy coefficient held for the first 5000 steps while the critic
# learns the QP's values (a second try tuned the coefficient against the frozen actor: 1 -> 4.5, and the released
# actor maximised entropy, falling within 0.3 s), the coefficient starting at 0.05 (the QP earns about 2.4 per step;
# at 1, the entropy term of a std-0.05 policy is worth 16 per step), and the actor learning at 1/100 of the critic's
# rate: the third try's released actor tipped the QP over within a few dozen updates (see ../README.md).
train:
  total_steps: 120000
  learning_starts: 0         # no uniformly random warm-up actions: they tip the QP over as well
  checkpoint_every: 10000
  eval_every: 50000
  eval_episodes: 2
  seed: 18
env:
  residual:
    enabled: true
  qp:
    random_pushes: true
sac:
  zero_initial_action: true
  log_std_init: -3.0
  critic_warmup_steps: 5000
  ent_coef_init: 0.05
  actor_lr_scale: 0.01
