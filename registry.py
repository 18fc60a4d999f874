"""Names the CLI knows, mapped to the modules that implement them (imported lazily).

A run module exposes   ``add_run_arguments(parser)`` and ``run(args) -> int | None``.
A task module exposes  ``add_train_arguments(parser)``, ``train(args)``,
                       ``add_eval_arguments(parser)`` and ``evaluate(args)``.
A bench module exposes ``bench(quick: bool) -> list[leglab.bench.BenchResult]``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Entry:
    summary: str
    module: str


RUNS: dict[str, Entry] = {
    "cartpole": Entry("Drake cart-pole balanced by a trained policy (RoboCup one-leg thesis validation task)", "leglab.examples.cart_pole"),
    "humanoid-walk": Entry("G1 humanoid walking under IS-MPC + inverse-dynamics QP, with pushes and slope", "leglab.examples.humanoid_walk"),
    "humanoid-push-study": Entry("G1 walking: largest recovered push (bisection) and success over seeds/slope", "leglab.examples.humanoid_push_study"),
    "biped3": Entry("three-link planar biped under virtual-constraint PD control or a trained agent", "leglab.examples.biped3"),
    "g1-one-leg": Entry("G1 stands on one leg: inverse-dynamics QP, SAC policy or both (RoboCup one-leg thesis)", "leglab.examples.g1_one_leg"),
    "go2-walk": Entry("Unitree Go2 walks velocity commands: trotting prior alone or a trained policy (QRC 2024 Go2 paper)", "leglab.examples.go2_walk"),
    "go2-course": Entry("Go2 on a QRC-like course: policy switching, fall recovery, stuck detection, escape, path following", "leglab.examples.go2_course"),
}

TASKS: dict[str, Entry] = {
    "cartpole": Entry("leglab/CartPole-v0: balance, pole < 12 deg, cart < 0.4 m", "leglab.examples.cart_pole"),
    "humanoid-footstep": Entry("leglab/HumanoidFootstep-v0: PPO displaces IS-MPC footsteps", "leglab.examples.humanoid_footstep"),
    "biped3": Entry("leglab/Biped3Link-v0: DDPG/TD3 torques for the three-link biped", "leglab.examples.biped3"),
    "ant": Entry("leglab/AntSensors-v0: PPO/TD3/SAC walk the Ant at 0.5 m/s over sensor configurations v0-v6", "leglab.examples.ant"),
    "ant-study": Entry("PPO vs TD3 vs SAC over the Ant's sensor configurations and DR: grid runner and report", "leglab.examples.ant_study"),
    "g1-one-leg": Entry("leglab/G1OneLeg-v0: SAC joint velocities, stand on one leg (RoboCup one-leg thesis)", "leglab.examples.g1_one_leg"),
    "go2": Entry("leglab/Go2Velocity-v0: PPO (asymmetric actor-critic) blind Go2 velocity tracking, trotting prior or none", "leglab.examples.go2"),
    "go2-course": Entry("Go2 course experiments: course time and completion per escape strategy, fall recovery, stuck precision/recall (eval only)", "leglab.examples.go2_course"),
}

BENCHES: dict[str, Entry] = {
    "adapter": Entry("gym adapter vs pydrake.gym.DrakeGymEnv, reset cost, vector scaling", "leglab.examples.bench_adapter"),
    "walking": Entry("IS-MPC solve, inverse-dynamics QP, closed-loop real-time factor", "leglab.examples.bench_walking"),
    "footstep": Entry("humanoid footstep agent env steps/s, single and vectorized", "leglab.examples.bench_footstep"),
    "biped3": Entry("three-link biped simulation rate", "leglab.examples.bench_biped3"),
    "ant": Entry("Ant sensor env agent steps/s per configuration, with and without domain randomization", "leglab.examples.ant_study"),
    "go2": Entry("Go2 env agent steps/s (5 and 10 ms plant steps), 2 workers, PPO with updates", "leglab.examples.bench_go2"),
    "sb3": Entry("SB3 gradient step of SAC, TD3 and PPO: default vs fused Adam", "leglab.examples.bench_sb3"),
    "ray": Entry("cart-pole env steps/s: RLlib with 1 and 2 env runners vs SB3 SubprocVecEnv", "leglab.examples.bench_ray"),
}
