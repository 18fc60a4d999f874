# The local reduced grid of the Ant study (Mock and Muknahallipatna 2023), in run order: the most decisive
# cells first. `leglab train ant-study` runs it (resumable); `leglab eval ant-study --report out/` reports it.
# The paper: 7 configurations x 3 algorithms x 2 (DR) x 5 repeats x 3 M steps. Here: 300 k steps, 1 repeat
# (more where time allows). Cost on this machine (1 core, measured): PPO ~25 min, SAC/TD3 ~3 h per run.
steps: 300000
blocks:
  - {algos: [ppo], sensors: [v2, v6], randomize: [false], seeds: [0]}   # PPO walks on v2, fails on v6?
  - {algos: [sac], sensors: [v2], randomize: [false], seeds: [0]}
  - {algos: [sac], sensors: [v6], randomize: [false], seeds: [0]}       # only SAC walks with IMUs?
  - {algos: [td3], sensors: [v2, v6], randomize: [false], seeds: [0]}
  - {algos: [ppo], sensors: [v0, v1, v3, v4, v5], randomize: [false], seeds: [0]}
  - {algos: [ppo, td3, sac], sensors: [v2], randomize: [true], seeds: [0]}
  - {algos: [ppo], sensors: [v2, v6], randomize: [false], seeds: [1, 2]}
