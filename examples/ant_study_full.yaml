# The full protocol of Mock and Muknahallipatna 2023 on leglab/AntSensors-v0: 3 algorithms x 7 sensor
# configurations x 2 (with and without domain randomization) x 5 repeats x 3 M env steps = 210 runs.
# Each run is `leglab train ant --set train.algo=A --set env.sensors=S --set env.randomize=R
# --set train.seed=K --set train.total_steps=3000000 --set train.out=RUNS/A_S_drR_sK`
# (`leglab train ant-study --grid examples/ant_study_full.yaml --list` prints all 210 command lines);
# for a cluster sweep, the axes below are the sweep's grid and `task`/`fixed` its constant part.
task: ant
steps: 3000000
axes:
  train.algo: [ppo, td3, sac]
  env.sensors: [v0, v1, v2, v3, v4, v5, v6]
  env.randomize: [false, true]
  train.seed: [0, 1, 2, 3, 4]
fixed:
  train.total_steps: 3000000
  train.torch_threads: 1
blocks:
  - {algos: [ppo, td3, sac], sensors: [v0, v1, v2, v3, v4, v5, v6], randomize: [false, true], seeds: [0, 1, 2, 3, 4]}
