# The full protocol of Mock and Muknahallipatna 2023 on leglab/AntSensors-v0: 3 algorithms x 7 sensor
# configurations x 2 (with and without domain randomization) x 5 repeats x 3 M env steps = 210 runs.
# Each run is `leglab train ant --set train.algo=A --set env.sensors=S --set env.randomize=R
# --set train.seed=K --set train.total_steps=3000000 --set train.out=RUNS/A_S_drR_sK`
# (`leglab train ant-study --grid examples/ant_study_full.yaml --list` prints all 210 command lines).
# On a Ray cluster, one Ray task per run (SB3, as the paper; RLlib has no TD3), runs on shared storage:
#   leglab train ant-study --grid examples/ant_study_full.yaml --runs /nfs/ant_study_full --address auto
# then `leglab eval ant-study --runs /nfs/ant_study_full --report out/ant_study_full`.
# About 210 x 3 M / (50-100 steps/s per core for SAC/TD3, 200 for PPO): ~2,000 core-hours.
steps: 3000000
blocks:
  - {algos: [ppo, td3, sac], sensors: [v0, v1, v2, v3, v4, v5, v6], randomize: [false, true], seeds: [0, 1, 2, 3, 4]}
