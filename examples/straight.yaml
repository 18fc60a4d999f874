# G1 walks straight ahead at 0.2 m/s: 21 steps of 0.16 m (T_ss 0.6 s + T_ds 0.2 s), then a closing step.
# leglab run humanoid-walk --scenario straight [--speed 0.1..0.3] [--forces random] [--slope 3,1]
planner:
  velocity_segments:
    - [17.0, 0.2, 0.0, 0.0]   # [duration s, vx m/s, vy m/s, omega rad/s]
