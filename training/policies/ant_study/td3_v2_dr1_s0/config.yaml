# env_id: leglab/AntSensors-v0  seed: 0  git_sha: e229bb73ea6b9ab997b797b3236329ddde6f520e
train:
  algo: td3
  total_steps: 300000
  envs: 1
  seed: 0
  eval_every: 25000
  eval_episodes: 2
  checkpoint_every: 25000
  keep_checkpoints: 2
  init_from: ''
  net_arch: [256, 256]
  learning_rate: 0.001
  gamma: 0.99
  batch_size: 100
  buffer_size: 300000
  learning_starts: 100
  train_freq: 1000
  gradient_steps: 1000
  n_steps: 1024
  n_epochs: 10
  action_noise: 0.1
  normalize_observations: false
  normalize_rewards: false
  out: training/policies/ant_study/td3_v2_dr1_s0
  progress: false
  torch_threads: 1
  fused_optimizer: false
env:
  sensors: v2
  randomize: true
  agent_step_sec: 0.05
  episode_steps: 1000
  flip_tilt_deg: 90.0
  reset_noise_rad: 0.05
  initial_height_m: 0.56
  model:
    time_step_sec: 0.01
    actuation: position
    kp_Nm_per_rad: 100.0
    kd_Nm_s_per_rad: 10.0
    torque_limit_Nm: 30.0
    exclude_self_collisions: true
    scale_torque_by_gear: true
    effort_limit_from_forcerange: true
  noise:
    body_position_m: 0.005
    body_quaternion: 0.005
    actuator_position_rad: 0.005
    actuator_velocity_rad_per_s: 0.05
    actuator_load_Nm: 0.05
    foot_force_N: 0.1
    accelerometer_m_per_s2: 0.1
    gyroscope_rad_per_s: 0.01
  reward:
    target_vx: 0.5
    alive: 1.0
    w_action: -0.05
    w_velocity: -0.05
    w_target_velocity: -1.0
    w_drift: -0.5
    w_quaternion: -0.5
  randomization:
    mass_scale: [0.8, 1.2]
    inertia_scale: [0.5, 1.5]
    friction: [0.5, 1.25]
    stiffness_scale: [0.8, 1.2]
    friction_loss_Nm: [0.0, 0.3]
    damping_scale: [0.5, 1.5]
    reflected_inertia_scale: [0.8, 1.2]
  episode_log: /work/main/training/policies/ant_study/td3_v2_dr1_s0/episodes.csv
  episode_log_start_steps: 0
