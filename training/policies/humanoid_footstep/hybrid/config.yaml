# seed: 3  git_sha: 39e6c398da382631fb1f8bbf021cce1195ad2343
train:
  algo: ppo
  total_steps: 400000
  envs: 1
  seed: 3
  eval_every: 1000000
  eval_episodes: 5
  checkpoint_every: 4096
  net_arch: [64, 64]
  learning_rate: 0.0003
  gamma: 0.99
  batch_size: 64
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 1
  n_steps: 256
  n_epochs: 10
  ent_coef: 0.0
  action_noise: 0.1
  normalize_observations: true
  normalize_rewards: true
  out: runs/footstep_hybrid3
  progress: false
  torch_threads: 1
env:
  plans: [spot, forward, backward, left, right, turn_left, turn_right]
  approach: 3
  xi: 0.9
  learn_xi: false
  policy_type: hybrid
  residual_gate: false
  learned_angular_momentum: false
  frame_stack: 1
  action_repeat: 10
  control_period_sec: 0.01
  num_displaced: 6
  random_forces: true
  force_probability: 0.03
  slope: curriculum
  slope_range_deg: [3.4, 6.8]
  fixed_slope_deg: [1.0, 3.0]
  curriculum:
    enabled: true
    initial_level: 100
    max_level: 100
    slope_min_deg: 3.4
    slope_max_deg: 6.8
    success_points: 2
    failure_points: 1
    level_up_points: 6
  reward:
    alive_bonus: 1.0
    penalty: -10.0
    fall_factor: 3.0
    com_height: 0.66
    w_h: 10.0
    w_a_swing: -0.001
    w_a_ds: 0.05
    checkpoint_every: 3
    checkpoint_bonus: 5.0
    end_bonus: 20.0
    w_vx: 0.5
    sigma_vx: 0.1
    w_vy: 0.5
    sigma_vy: 0.1
    w_f1: 0.0
    sigma_f1: 0.01
    w_f2: 0.5
    sigma_f2: 0.01
    w_L: 0.5
    sigma_L: 2.0
  energy_gain: 20.0
  energy_threshold: 0.004
  energy_hold_sec: 0.5
  initial_ds_duration: 2.0
  extra_time_sec: 1.0
log_std_init: -2.0
act_logit_init: -1.0
