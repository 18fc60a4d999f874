# seed: 0  git_sha: 99fb6009e933eb3398b110ac658ac490c3fe901d
train:
  algo: ddpg
  total_steps: 40000
  envs: 1
  seed: 0
  eval_every: 10000
  eval_episodes: 3
  checkpoint_every: 10000
  net_arch: [256, 256]
  learning_rate: 0.001
  gamma: 0.99
  batch_size: 256
  buffer_size: 200000
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  n_steps: 1024
  n_epochs: 10
  action_noise: 0.1
  normalize_observations: false
  out: /tmp/b3/ddpg
  progress: false
  torch_threads: 1
env:
  model:
    walker:
      biped:
        m1: 7.0
        m2: 7.0
        m3: 17.0
        l1: 0.5
        l2: 0.5
        l3: 0.35
        g: 9.81
      min_step_length_m: 0.05
      initial_q: [-0.2572, 0.2572, 0.2492]
      initial_dq: [0.9149, -0.6658, 3.5824]
    pd:
      alpha: 0.214
      step_angle: 0.27
      clearance: 0.15
      k1p: 152.0
      k1d: 15.0
      k2p: 74.0
      k2d: 15.7
      decouple_torso: true
      torque_limit: 30.0
    sim:
      integration_scheme: runge_kutta3
      accuracy: 1.0e-05
      max_step_size: 0.02
      log_period_sec: 0.005
      stall_time_sec: 3.0
    control_period_sec: 0.01
    noise_sigma: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    seed: 0
  reward:
    max_speed: 1.0
    w_speed: 0.5
    torso_target: 0.5235987755982988
    w_torso: 0.125
    survival: 0.5
    z_target: 0.48
    w_hip_height: 1.5
    w_swing_height: 3.0
    w_symmetry: 4.0
    w_effort: 0.0
    w_step: 0.0
    w_impact: 0.0
    w_mimic: 0.02
  success_steps: 10
  episode_time_sec: 20.0
  reset_noise: [0.01, 0.01, 0.01, 0.05, 0.05, 0.05]
  reset_on_limit_cycle: true
bc_init_episodes: 0
bc_epochs: 60
