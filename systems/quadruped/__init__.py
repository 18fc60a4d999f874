"""leglab.systems.quadruped: the Go2's gait prior, action latency, observations, reward terms and fall detection.

- leg_kinematics: foot position and analytic inverse kinematics of one Go2 leg (hip frame).
- TrottingGenerator (trotting_generator): trotting trajectory generator with Raibert-style foot placement,
  a swing-height profile and leg IK; its frequency is modulated by an input (Iscen et al. 2018, PMTG).
- ActionLatency (action_latency): the policy action delayed by a per-episode latency (a Context parameter).
- Go2Observation (observation): the QRC 2024 Go2 paper's 45-entry actor observation and three EMAs of it.
- Go2RewardTerms (reward_terms): legged_gym's and the paper's reward terms, one entry each.
- FallDetector (fall_detector): tilt beyond a limit held for a time (the paper: 60 deg for 1 s).
- HeightScan (height_scan): terrain heights on a grid around the base (legged_gym's measured heights), for the
  critic.
"""
