"""RLlib backend on a two-node Ray cluster on this machine, started by the test itself.

``ray.cluster_utils.Cluster`` starts a head node and a second node (each its own raylet with 1 CPU) on this
machine's address (Ray rewrites a 127.0.0.1 bootstrap address to the node's own IP, so nodes bound to 127.0.0.1
only cannot be joined by a driver: the nodes take the default address). ``leglab train cartpole --backend rllib
--address ... --workers 2`` must place one env runner on each node (torch at one thread in each), checkpoint,
resume from the checkpoint, and ``leglab eval`` must load the result. After the cluster is shut down no Ray
process of its session may be left.
"""

from __future__ import annotations

import json
import os
import time

import pytest

pytest.importorskip("ray.rllib")

from leglab import cli  # noqa: E402

PPO_SHORT = ["--set", "train.algo=ppo", "--set", "train.n_steps=256", "--set", "train.batch_size=128",
             "--set", "train.n_epochs=2", "--set", "train.normalize_observations=true",
             "--set", "train.normalize_rewards=true", "--eval-every", "0", "--checkpoint-every", "0", "--no-progress"]


def _descendants(pid: int) -> set[int]:
    """Process ids below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as f:
                state, ppid = f.read().rsplit(")", 1)[1].split()[:2]
        except (OSError, ValueError):
            continue
        if state != "Z":  # a zombie has exited; it only waits to be reaped
            children.setdefault(int(ppid), []).append(int(name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _processes_naming(text: str) -> set[int]:
    """Live processes whose command line contains ``text``."""
    pids = set()
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/cmdline", "rb") as f:
                if text.encode() in f.read():
                    pids.add(int(name))
            with open(f"/proc/{name}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] == "Z":  # a zombie is gone, only not yet reaped
                    pids.discard(int(name))
        except OSError:
            continue
    return pids


@pytest.mark.slow
def test_two_node_cluster_training_checkpoint_resume_eval(tmp_path, capsys):
    import ray
    from ray.cluster_utils import Cluster

    before = _descendants(os.getpid())
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    session = os.path.basename(cluster.head_node.get_session_dir_path())
    try:
        second = cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        nodes = {cluster.head_node.node_id, second.node_id}
        assert len(nodes) == 2
        out = str(tmp_path / "run")
        common = ["train", "cartpole", "--backend", "rllib", "--address", cluster.address, "--workers", "2",
                  "--out", out] + PPO_SHORT
        # Batch per iteration = n_steps x 2 runners = 512 agent steps: 2 iterations, then 2 more on resume.
        assert cli.main(common + ["--steps", "1024"]) == 0
        meta = json.load(open(os.path.join(out, "rllib_checkpoint.json")))
        assert meta["backend"] == "rllib" and meta["algo"] == "ppo"
        assert meta["timesteps"] >= 1024
        assert sorted(meta["env_runner_nodes"]) == sorted(nodes), "one env runner on each node"
        assert meta["env_runner_torch_threads"] == [1, 1]
        first_steps = meta["timesteps"]

        assert cli.main(common + ["--steps", "2048", "--resume"]) == 0
        meta = json.load(open(os.path.join(out, "rllib_checkpoint.json")))
        assert meta["timesteps"] >= 2048 > first_steps
        assert meta["timesteps"] - first_steps <= 1100, "resume continued the step counter, not from 0"
        assert sorted(meta["env_runner_nodes"]) == sorted(nodes)
        assert sorted(os.listdir(os.path.join(out, "tb"))) == ["rllib_1", "rllib_2"]
        assert not ray.is_initialized(), "the runner disconnects from the cluster it joined"
        capsys.readouterr()

        assert cli.main(["eval", "cartpole", "--policy", out, "--episodes", "2"]) == 0
        assert "episodes 2" in capsys.readouterr().out
        from ray.rllib.connectors.env_to_module import EnvToModulePipeline

        from leglab.training import rllib_runner

        connector = os.path.join(out, rllib_runner.CHECKPOINT_DIR, rllib_runner.CONNECTOR_PATH)
        pipeline = EnvToModulePipeline.from_checkpoint(connector)
        assert rllib_runner._filter_from_pipeline(pipeline) is not None, "the observation filter is checkpointed"
    finally:
        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()

    deadline = time.time() + 30
    while time.time() < deadline:
        left = _processes_naming(session) | (_descendants(os.getpid()) - before)
        if not left:
            break
        time.sleep(0.5)
    assert not left, f"processes left after shutdown: {sorted(left)}"
