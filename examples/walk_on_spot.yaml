# G1 steps in place: 21 steps (T_ss 0.6 s + T_ds 0.2 s), then a closing step.
# leglab run humanoid-walk --scenario walk_on_spot [--forces random] [--slope 3,1]
planner:
  velocity_segments:
    - [17.0, 0.0, 0.0, 0.0]   # [duration s, vx m/s, vy m/s, omega rad/s]
