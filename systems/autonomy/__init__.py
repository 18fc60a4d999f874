"""The behaviour layer of the QRC 2024 Go2 paper (Secs. 5.1.4, 5.2, 6) as Drake LeafSystems, one per module:
policy switching, fall detection (``leglab.systems.quadruped.fall_detector``) and recovery, leg odometry, stuck
detection, randomized escape, path following with artificial-potential-field obstacle avoidance from a range
scan, and the selector that applies the policy in use to the joints."""
