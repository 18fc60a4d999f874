# leglab sweep cartpole --grid examples/sweep_cartpole.yaml --out runs/sweep_cartpole
# Two learning rates x two PPO epoch counts, three seeds each: 12 RLlib trials of 20 000 agent steps.
# Keys are dotted task-config keys, values are spelled as after `--set KEY=`.
search: grid
algorithms: [ppo]
seeds: [0, 1, 2]
budget_steps: 20000
metric: rollout/ep_rew_mean
sets:
  - train.n_steps=1000
  - train.batch_size=250
grid:
  train.learning_rate: [0.001, 0.0003]
  train.n_epochs: [5, 10]
workers: 0
checkpoint_every_iterations: 5
# A random search instead: search: random, num_samples: 8, and axes such as
# random:
#   train.learning_rate: {kind: loguniform, low: 0.0001, high: 0.003}
#   train.gamma: {kind: choice, values: ["0.98", "0.99", "0.995"]}
