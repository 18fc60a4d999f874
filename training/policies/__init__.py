"""leglab.training.policies: custom SB3 policies (hybrid Gaussian-Bernoulli)."""
