# Issue #13 pretraining on the reduced-order LIP env (leglab/HumanoidFootstepLip-v0): where stepping matters.
#   leglab train humanoid-footstep --config training/policies/humanoid_footstep/lip_pretrain.yaml --out DIR [--resume]
# A Gaussian policy displacing the fixed plan (approach 3, xi 0.9) through the energy observer's residual gate (it
# acts only while a disturbance is detected), a small entropy bonus against the collapse of its std; IS-MPC at 0.05 s on the LIP
# (about 12x the G1 env's agent steps per CPU second); the random-force protocol, the strong-push protocol with its
# upper magnitude opened by the curriculum (20 N at level 0 -> 20-80 N at level 100), slopes of the report's own
# experiments (magnitudes up to 1-4 deg about x and y at the top level). IS-MPC may stay infeasible for 1 s
# before the episode ends (env.mpc.failure_sec): with the push battery's rule (the first infeasible solve ends it)
# a strong push ended the episode within one IS-MPC tick, before any displacement could act, and a first run
# (hybrid Gaussian-Bernoulli policy, 0.4 M steps) learned to leave the footsteps alone (act decision off,
# displacement std 0.135 -> 0.027). A second, with failure_sec 1 and the hybrid policy, did the same by 0.55 M steps
# (held-out LIP episodes identical to IS-MPC alone; std 0.128 -> 0.039).
train:
  algo: ppo
  total_steps: 2000000
  envs: 2
  seed: 13
  ent_coef: 0.001
  checkpoint_every: 50000
  keep_checkpoints: 0        # every checkpoint stays: `leglab eval humanoid-footstep --curve` evaluates them
env:
  model: lip
  approach: 3
  policy_type: gaussian
  residual_gate: true
  lip:
    period_sec: 0.05
  strong_pushes:
    enabled: true
  mpc:
    failure_sec: 1.0         # IS-MPC may stay infeasible (walking its softened plan) 1 s before mpc_failure
  curriculum:
    slope_min_deg: 1.0
    slope_max_deg: 4.0
    push_start_fraction: 0.0
  reward:
    w_f1: 0.0
