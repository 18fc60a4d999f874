train:
  algo: ppo
  total_steps: 2048
  envs: 2
  seed: 17
  eval_every: 0
  eval_episodes: 5
  checkpoint_every: 50000
  keep_checkpoints: 0
  init_from: ''
  net_arch: [64, 64]
  learning_rate: 0.0003
  gamma: 0.99
  batch_size: 64
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 1
  n_steps: 1024
  n_epochs: 10
  ent_coef: 0.001
  action_noise: 0.1
  normalize_observations: true
  normalize_rewards: true
  out: out/footstep_imitation_g1_hybrid7
  progress: false
  torch_threads: 1
  worker_timeout_sec: 600.0
  fused_optimizer: false
env:
  approach: 3
  xi: 0.9
  learn_xi: false
  policy_type: hybrid
  residual_gate: false
  control_period_sec: 0.01
  num_displaced: 6
  max_rate_xy: 3.0
  random_forces: false
  force_probability: 0.03
  energy_gain: 20.0
  energy_threshold: 0.004
  energy_hold_sec: 0.5
  initial_ds_duration: 2.0
  model: g1
  lip:
    plant:
      mass_kg: 33.3
      sole_half_length: 0.085
      sole_half_width: 0.0275
      zmp_lag_sec: 0.0
      zmp_noise_std_m: 0.0
      zmp_noise_correlation_sec: 0.0
      force_gain: 1.0
      slope_gravity_gain: 0.1
      seed: 0
    fall_com_offset_m: 0.25
    period_sec: 0.01
  strong_pushes:
    enabled: true
    low_n: 20.0
    high_n: 80.0
    period_sec: 2.0
    first_sec: 2.5
    jitter_sec: 0.8
    duration_sec: 0.1
    body_name: torso_link
  mpc:
    footsteps: fixed
    step_timing: false
    failure_sec: 1.0
  expert: false
  observe_next_delta: true
  observe_external_force: true
  plans: [spot, forward, backward, left, right, turn_left, turn_right]
  learned_angular_momentum: false
  frame_stack: 1
  action_repeat: 1
  slope: curriculum
  slope_range_deg: [3.4, 6.8]
  fixed_slope_deg: [1.0, 3.0]
  curriculum:
    enabled: true
    initial_level: 0
    max_level: 100
    slope_min_deg: 1.0
    slope_max_deg: 4.0
    success_points: 2
    failure_points: 1
    level_up_points: 6
    push_start_fraction: 0.0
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
  extra_time_sec: 1.0
log_std_init: -2.0
act_logit_init: -1.0
imitation:
  episodes: 40
  noise_std: 0.1
  curriculum_level: 100
  epochs: 60
  batch_size: 256
  learning_rate: 0.001
  seed: 0
  dagger_rounds: 3
  dagger_episodes: 40
  dagger_beta: 0.5
  resume_from: ''
  act_window_sec: 0.75
  act_loss_weight: 0.01
  refit: false
