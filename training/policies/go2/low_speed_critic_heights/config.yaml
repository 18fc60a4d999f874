# env_id: leglab/Go2Velocity-v0  seed: 13  git_sha: 05a0d525769e936cc10f167f79a2d4591fbb3452
train:
  algo: ppo
  total_steps: 600000
  envs: 2
  seed: 13
  eval_every: 0
  eval_episodes: 5
  checkpoint_every: 50000
  keep_checkpoints: 0
  init_from: training/policies/go2/low_speed_stairs
  init_pad_observation: true
  net_arch: [128, 256, 128]
  learning_rate: 0.0001
  gamma: 0.99
  batch_size: 512
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 1
  n_steps: 1024
  n_epochs: 5
  ent_coef: 0.0
  action_noise: 0.1
  normalize_observations: true
  normalize_rewards: false
  out: out/go2/low_speed_critic_heights
  progress: false
  torch_threads: 1
  worker_timeout_sec: 600.0
  fused_optimizer: false
env:
  policy: low_speed
  stage: 1
  locomotion:
    plant:
      time_step: 0.01
      pd_kp: 28.0
      pd_kd: 0.7
      ground_friction: 1.0
      self_collisions: false
      terrain_boxes: []
      ground_collision: halfspace
    agent_period_sec: 0.02
    prior: tg
    tg:
      base_frequency_hz: 2.5
      min_frequency_hz: 1.0
      max_frequency_hz: 4.0
      duty_factor: 0.5
      swing_height_m: 0.08
      max_half_step_m: 0.15
      step_gain: 1.0
      phase_lead_sec: 0.0
      velocity_gain_sec: 0.15
      stance_load_kg: 16.1
      stance_kp: 28.0
      foot_x_offset_m: 0.02
      base_height_offset_m: 0.0
    recovery:
      period_sec: 0.02
      relax_sec: 1.0
      torque_fraction: 0.25
      folded_pose: [0.0, 1.2, -2.6, 0.0, 1.2, -2.6, 0.0, 1.2, -2.6, 0.0, 1.2, -2.6]
      stand_timeout_sec: 5.0
      tilted_sec: 3.0
      tilted_deg: 35.0
      roll_tilt_deg: 30.0
      roll_prep_pose: [0.8, 3.4, -2.6, 1.04, 1.2, -2.6, 0.8, 4.4, -2.6, 1.04, 1.2,
        -2.6]
      roll_push_pose: [0.8, 3.4, -0.9, 1.04, 1.2, -2.6, 0.8, 4.4, -0.9, 1.04, 1.2,
        -2.6]
      roll_prep_sec: 1.0
      roll_push_sec: 0.2
      roll_hold_sec: 0.6
      roll_righted_tilt_deg: 60.0
      roll_fold_sec: 1.0
      rise_pose: [0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5]
      rise_sec: 1.0
      rise_hold_sec: 3.0
      level_gain: 1.5
      level_max_m: 0.08
      roll_back_tilt_deg: 120.0
      roll_repeats: 2
      upright_tilt_deg: 25.0
      upright_hold_sec: 1.0
    action_scale: 0.25
    frequency_scale_hz: 1.0
    ema_alphas: [0.5, 0.8, 0.95]
    max_latency_sec: 0.035
    fall_tilt_deg: 60.0
    fall_hold_sec: 1.0
    command_period_sec: 5.0
    command_count: 4
    max_command_rate: [1.0, 1.0, 1.0]
    push_slots: 0
    torque_scaling: false
  episode_time_sec: 10.0
  reward_weights: {}
  fall_cost: 1.0
  only_positive_rewards: true
  command_vx: [-1.0, 1.0]
  command_vy: [-1.0, 1.0]
  command_wz: [-1.0, 1.0]
  zero_command_probability: 0.1
  randomization:
    enabled: true
    added_mass_kg: [-1.0, 5.0]
    friction: [0.05, 1.0]
    friction_combine: average
    terrain_friction: 0.3
    payload_kg: [0.0, 1.0]
    payload_position_m: 0.1
    torque_multiplier: [0.95, 1.05]
    latency_sec: [0.015, 0.035]
  terrain:
    kind: mixed
    mixed_kinds: [flat, slope, steps, steps]
    mixed_steps_at_m: [60.0, 0.0]
    slope_deg: [0.0, 10.0]
    step_height_m: 0.05
    step_depth_m: 0.3
    steps: 4
    extent_m: 4.0
    layout_seed: 0
  critic_heights:
    enabled: true
    spacing_m: 0.1
    x_range_m: [-0.5, 0.5]
    y_range_m: [-0.3, 0.3]
    offset_m: 0.3
    scale: 5.0
  terminate_on_fall: true
  terminate_on_base_contact: true
  initial_joint_noise_rad: 0.05
  idle_probability: 0.05
  idle_max_sec: 2.0
  idle_policy: training/policies/go2/stationary/model.zip
  stand_up_hold_sec: 1.5
  fallen_start_height_m: 0.35
  fallen_start_blend: 0.5
  fallen_start_uniform_probability: 0.0
  fallen_start_folded_probability: 0.0
  stood_up_reward: remaining
  pushes_per_episode: 4
  push_force_N: 50.0
  push_duration_sec: 0.1
policy:
  critic_arch: [256, 256]
  log_std_init: -1.0
  activation: elu
  target_kl: 0.02
