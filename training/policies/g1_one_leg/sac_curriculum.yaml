# leglab train g1-one-leg --config training/policies/g1_one_leg/sac_curriculum.yaml
# SAC on leglab/G1OneLeg-v0 with the thesis's reward, action space, rates, network, learning rate and batch (table
# 4.1) and the gamma of its best run (legendary-cloud, table 4.5: 0.999), plus structure for a 2-core budget:
#  - gamma 0.999: with 0.99 (a 2 s horizon) the -10 failure is worth 10 steps of standing, and lifting the foot at
#    once and falling after 1 s returns about as much as standing still forever; the 0.99 agent learned exactly
#    that (saturated actions, a fall at ~1 s; out/g1_one_leg_sac2_g099);
#  - velocity commands capped at 3 % of the G1's URDF maximum joint velocities (0.6-1.0 rad/s) instead of 10 %
#    (2-3.2 rad/s): 10 % of the Nao's documented maxima (about 4.2-6.4 rad/s) is 0.4-0.64 rad/s; the G1's URDF
#    maxima (32/20/32/20/30/30 rad/s) are 3-8x the Nao's, on a robot 2.5x taller; at 10 % one saturated
#    20 ms step moves a hip 0.064 rad (the torso ~4 cm), and the
#    10 %-agents (gamma 0.99 and 0.999) saturated their actions and fell within ~1 s. `run` and `eval` take
#    the velocity fraction (and the other action/observation keys) from the policy's config.yaml;
#  - a curriculum of start states: a share of the training episodes (80 % -> 30 % over 400 k steps) starts from a
#    state of the model-based QP's one-leg trajectory (0-6 s: standing, CoM shift, lift, foot held at 5 cm), the
#    rest standing; periodic evaluations and `leglab eval` always start standing;
#  - gSDE exploration with a small initial noise and a lower target entropy (velocity commands integrate
#    into joint targets: white noise random-walks the pose);
#  - observation normalization (VecNormalize) on top of the thesis's fixed [-1, 1] ranges;
#  - 4 env steps then 2 gradient steps: half an update per env step (SB3: one). An update costs ~16 ms here and
#    an env step ~2.5 ms, so in a wall-clock budget this keeps the number of updates and doubles the data.
train:
  out: out/g1_one_leg_sac2
  total_steps: 1000000
  eval_every: 25000
  eval_episodes: 3
  checkpoint_every: 25000
  learning_starts: 1000
  train_freq: 4
  gradient_steps: 2
  normalize_observations: true
  gamma: 0.999
env:
  model:
    velocity_fraction: 0.03
  curriculum:
    reference_share_start: 0.8
    reference_share_end: 0.3
    anneal_steps: 400000
    reference_max_sec: 6.0
    reference_period_sec: 0.1
sac:
  use_sde: true
  log_std_init: -3.0
  ent_coef_init: 0.1
  target_entropy: -15.0
