# Issue #13 fine-tuning on the full G1 env (leglab/HumanoidFootstep-v0) from the LIP-pretrained policy:
#   leglab train humanoid-footstep --config training/policies/humanoid_footstep/lip_pretrain.yaml \
#       --config training/policies/humanoid_footstep/g1_finetune.yaml --out DIR        # then --out DIR --resume
# The same task as the pretraining (layered over lip_pretrain.yaml), on the G1 and the inverse-dynamics QP at the G1's
# rates, starting from the pretrained weights and observation statistics (train.init_from).
train:
  total_steps: 200000
  seed: 14
  checkpoint_every: 10000
  init_from: training/policies/humanoid_footstep/lip_pretrain   # a checkpoint folder: weights + observation statistics
env:
  model: g1
