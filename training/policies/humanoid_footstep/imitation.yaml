# Issue #13: the footstep agent warm-started by imitation of the model-based expert, a shadow adaptive IS-MPC
# beside the fixed one (env.expert), through a fast displacement channel (100 Hz agent, 3 m/s offset rate: through
# the IS-MPC report's channel, 10 Hz and 0.3 m/s, even the expert's footsteps recover only 34 N at mid single
# support on the G1, against 62 N), without the residual gate (the expert's action is near zero in nominal walking);
# layered after lip_pretrain.yaml:
#   leglab train humanoid-footstep --config training/policies/humanoid_footstep/lip_pretrain.yaml \
#       --config training/policies/humanoid_footstep/imitation.yaml --out DIR
train:
  total_steps: 2048
  seed: 17
  n_steps: 1024
env:
  action_repeat: 1
  max_rate_xy: 3.0
  residual_gate: false
imitation:
  episodes: 200
  noise_std: 0.1
  epochs: 30
  seed: 0
