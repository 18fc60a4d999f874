# G1 validation route: straight, a left turn, a sideways segment, a right turn, straight (24 steps + closing).
# leglab run humanoid-walk --scenario validation_route [--forces random] [--slope 3,1]
planner:
  velocity_segments:          # [duration s, vx m/s, vy m/s, omega rad/s], body frame of the path
    - [3.2, 0.2, 0.0, 0.0]    # 4 steps straight
    - [4.0, 0.15, 0.0, 0.2]   # 5 steps turning left (0.8 rad)
    - [4.0, 0.0, 0.06, 0.0]   # 5 steps sideways to the left (0.24 m)
    - [4.0, 0.15, 0.0, -0.2]  # 5 steps turning right (back to the start heading)
    - [4.0, 0.2, 0.0, 0.0]    # 5 steps straight
