# seed: 0  git_sha: af5f1b191eb304f1573984d2fd81d2779b99e187
train:
  algo: sac
  total_steps: 40000
  envs: 1
  seed: 0
  eval_every: 5000
  eval_episodes: 5
  checkpoint_every: 5000
  net_arch: [64, 64]
  learning_rate: 0.001
  gamma: 0.99
  batch_size: 256
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 1
  n_steps: 1024
  n_epochs: 10
  action_noise: 0.1
  normalize_observations: false
  out: /tmp/cp_sac1
  progress: false
  torch_threads: 1
env:
  control_period_sec: 0.01
  episode_time_sec: 10.0
  model:
    plant_time_step_sec: 0.002
    max_cart_speed: 5.0
    velocity_gain: 300.0
    max_pole_angle_deg: 12.0
    max_cart_position: 0.4
    com_weight: 10.0
    x_weight: 1.0
    alive_bonus: 1.0
    fail_penalty: -10.0
    initial_state_range: 0.05
    pushes: false
    push_force_N: 25.0
    push_period_sec: 1.0
    push_duration_sec: 0.01
    max_pushes: 60
