# Issue #13's comparison run: the footstep task trained on the full G1 env alone (no LIP pretraining), to be stopped
# at the wall time of pretraining + fine-tuning (14 067 s + 13 114 s = 27 181 s of training wall time):
#   leglab train humanoid-footstep --config training/policies/humanoid_footstep/lip_pretrain.yaml \
#       --config training/policies/humanoid_footstep/g1_finetune.yaml \
#       --config training/policies/humanoid_footstep/g1_only.yaml --out DIR        # then --out DIR --resume
train:
  total_steps: 2000000
  seed: 16
  init_from: ''
