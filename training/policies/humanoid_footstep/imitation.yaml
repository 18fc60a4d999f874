# Issue #13: the footstep agent warm-started by imitation of the model-based expert, a shadow adaptive IS-MPC
# beside the fixed one (env.expert), through a fast displacement channel (100 Hz agent, 3 m/s offset rate: there the
# expert's footsteps recover 50-56 N at mid single support on the G1, 1.8-2x IS-MPC fixed), without the residual
# gate (the expert's action is near zero in nominal walking), and IS-MPC at the G1's 0.01 s on the LIP (at the pretraining's 0.05 s the expert's footsteps recover 31 N at mid single support on
# the LIP, against 75 N at 0.01 s); layered after lip_pretrain.yaml:
#   leglab train humanoid-footstep --config training/policies/humanoid_footstep/lip_pretrain.yaml \
#       --config training/policies/humanoid_footstep/imitation.yaml --out DIR
train:
  total_steps: 2048
  seed: 17
  n_steps: 1024
env:
  lip:
    period_sec: 0.01
  action_repeat: 1
  max_rate_xy: 3.0
  residual_gate: false
imitation:
  episodes: 80
  noise_std: 0.1
  epochs: 60
  seed: 0
  dagger_rounds: 4           # the learner's own states, labelled by the expert: plain cloning drifted off the plan
  dagger_episodes: 40
