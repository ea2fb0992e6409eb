"""The GPU path (``device=cuda``): the same numbers as on the CPU, and a run with everything on the GPU.

Skipped without CUDA; ``benchmarks/gpu_check.sh`` runs them with ``-m gpu`` on a GPU machine.
"""
from __future__ import annotations

import copy

import pytest
import torch

pytestmark = [pytest.mark.gpu,
              pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")]


def _rollout(device, steps=30):
    """Observations, rewards and lambda of 16 Bottleneck envs under one fixed sequence of random actions."""
    from torchrl.envs.utils import step_mdp

    from torchrl_damac.envs import make_env

    env = make_env("bottleneck", num_envs=16, device=device, seed=3, domain_knowledge=True)
    actions = torch.randint(5, (steps, 16, 3), generator=torch.Generator().manual_seed(0))
    td = env.reset()
    out = []
    for t in range(steps):
        td.set(("agents", "action"), actions[t].to(device))
        td = env.step(td)
        out.append(td.get("next").select(("agents", "observation"), ("agents", "reward"),
                                         ("agents", "lambda")).cpu())
        td = step_mdp(td)
    return out


def test_env_and_lambda_on_cuda_match_the_cpu():
    for cpu, gpu in zip(_rollout("cpu"), _rollout("cuda")):
        for key in (("agents", "observation"), ("agents", "reward"), ("agents", "lambda")):
            torch.testing.assert_close(gpu.get(key), cpu.get(key), atol=1e-4, rtol=1e-4)


def test_damac_loss_on_cuda_matches_the_cpu():
    from tensordict import TensorDict

    from torchrl_damac import DAMACLoss
    from torchrl_damac.modules import make_actor, make_critic

    B, n, o = 256, 3, 18
    gen = torch.Generator().manual_seed(0)
    agents = lambda: {"observation": torch.randn(B, n, o, generator=gen),  # noqa: E731
                      "lambda": torch.rand(B, n, 1, generator=gen)}
    batch = TensorDict({
        "agents": TensorDict({**agents(), "action": torch.randint(5, (B, n), generator=gen)}, [B, n]),
        "next": TensorDict({"agents": TensorDict({**agents(), "reward": torch.randn(B, n, 1, generator=gen)},
                                                 [B, n]),
                            "done": torch.zeros(B, 1, dtype=torch.bool),
                            "terminated": torch.zeros(B, 1, dtype=torch.bool)}, [B]),
    }, [B])
    torch.manual_seed(1)
    cpu_loss = DAMACLoss(make_actor(n, o), make_critic(n, o), beta=1.0)
    gpu_loss = copy.deepcopy(cpu_loss).to("cuda")  # the same weights (an init on the GPU draws other numbers)
    results = {}
    for device, loss in (("cpu", cpu_loss), ("cuda", gpu_loss)):
        loss.make_value_estimator(gamma=0.99)
        out = loss(batch.to(device))
        (out["loss_actor"] + out["loss_qvalue"]).backward()
        # q_mean (Q at the buffer's actions) involves no sampling; the losses do (other RNG streams)
        results[device] = float(out["q_mean"])
        grads = [p.grad for p in loss.parameters() if p.grad is not None]
        assert grads and all(g.device.type == device for g in grads)
    assert results["cuda"] == pytest.approx(results["cpu"], rel=1e-4, abs=1e-5)


@pytest.mark.parametrize("num_seeds", [1, 3])
def test_a_run_on_cuda_keeps_everything_on_the_gpu(tmp_path, num_seeds):
    from hydra import compose, initialize_config_module

    from torchrl_damac.train import Trainer
    from torchrl_damac.train.app import to_run_config
    from torchrl_damac.train.config import register_configs

    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = to_run_config(compose(config_name="config", overrides=[
            "device=cuda", "train.episodes=8", "train.eval_every=4", "train.batch_size=64",
            "train.buffer_size=5000", "train.eval_episodes=2", "train.progress=false", "env.num_envs=4",
            "env.max_steps=20",
            "train.steps_per_update=20", "logger=none", f"train.num_seeds={num_seeds}"]))
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    assert all(p.device.type == "cuda" for p in trainer.loss.parameters())
    assert trainer.buffer.sample().get(("agents", "observation")).device.type == "cuda"
    seed_dirs = [tmp_path] if num_seeds == 1 else [tmp_path / f"seed{k}" for k in range(num_seeds)]
    assert all((d / "eval.csv").exists() for d in seed_dirs) and (tmp_path / "checkpoint.pt").exists()
