"""DAMAC's update against a plain-torch update of the same algorithm, measured in the same process.

    python -m benchmarks.ad_hoc.update_vs_plain [--agents 3 6] [--batch-size 1024] [--threads 1] [--seconds 3]
                                                [--repeats 3]

The peer is what one writes without TorchRL or TensorDict: per-agent weights ``[n, out, in]`` and one
``torch.bmm`` per layer, the critic input ``x_i = [o_1..o_n | 1h(u_j), j != i]`` built explicitly,
Algorithm 1's order (critic step, then the policies with the updated critic, then a soft update of both
targets by one ``torch._foreach_lerp_``), Adam (fused) for each. The same sizes as the paper (2 x 128
leaky ReLU, batch 1024, 5 actions, tau 1e-3). Ours is :class:`torchrl_damac.algorithms.Damac`'s
``update`` on a TensorDict replay sample. The two alternate, ``--repeats`` windows of ``--seconds``
each (:func:`benchmarks.timing.per_second`: the median over a window's timed blocks); printed: updates/s
(the median over the windows) and ours / plain.
"""
from __future__ import annotations

import argparse
import os
import statistics

import torch
import torch.nn.functional as F
from tensordict import TensorDict

from ..timing import per_second

OBS_PER_AGENT = {3: 18, 6: 36}  # Bottleneck's 3 agents; the 6-agent open map's observation size


def _linear_stack(n: int, sizes: list[int]) -> list[torch.Tensor]:
    params = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        bound = 1 / fan_in ** 0.5
        params += [torch.empty(n, fan_out, fan_in).uniform_(-bound, bound).requires_grad_(),
                   torch.empty(n, fan_out).uniform_(-bound, bound).requires_grad_()]
    return params


def _mlp(params: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """``x`` ``[n, B, in]`` through per-agent layers -> ``[n, B, out]``."""
    h = x.transpose(1, 2)  # [n, in, B]
    for k in range(0, len(params), 2):
        h = torch.bmm(params[k], h) + params[k + 1].unsqueeze(-1)
        if k + 2 < len(params):
            h = F.leaky_relu(h, 0.01)
    return h.transpose(1, 2)


class PlainDamac:
    """The DAMAC update (eq. 2-3, Algorithm 1) in plain torch, agents batched by ``bmm``."""

    def __init__(self, n: int, obs: int, actions: int = 5, hidden: int = 128, gamma: float = 0.99,
                 tau: float = 1e-3):
        self.n, self.A, self.gamma, self.tau = n, actions, gamma, tau
        self.actor = _linear_stack(n, [obs, hidden, hidden, actions])
        self.critic = _linear_stack(n, [n * obs + n * actions, hidden, hidden, actions])
        self.target_actor = [p.detach().clone() for p in self.actor]
        self.target_critic = [p.detach().clone() for p in self.critic]
        self.opt_actor = torch.optim.Adam(self.actor, lr=1e-3, fused=True)
        self.opt_critic = torch.optim.Adam(self.critic, lr=1e-3, fused=True)
        self.others = 1.0 - torch.eye(n)  # [n(i), n(j)]

    def critic_input(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``[n, B, n*o + n*A]``: row i is ``[o_1..o_n | 1h(u_j) for j != i, zeros for j = i]``."""
        B = obs.shape[1]
        joint = obs.transpose(0, 1).reshape(1, B, -1).expand(self.n, B, -1)
        one_hot = F.one_hot(action, self.A).float().transpose(0, 1)  # [B, n(j), A]
        others = (one_hot.unsqueeze(0) * self.others[:, None, :, None]).reshape(self.n, B, -1)
        return torch.cat((joint, others), -1)

    def update(self, obs, action, reward, next_obs, lam, beta: float = 1.0) -> None:
        """One update on ``obs, next_obs`` ``[n, B, o]``, ``action`` ``[n, B]``, ``reward, lam``
        ``[n, B]``."""
        with torch.no_grad():
            next_pi = F.softmax(_mlp(self.target_actor, next_obs), -1)  # [n, B, A]
            next_action = torch.multinomial(next_pi.reshape(-1, self.A), 1).reshape(self.n, -1)
            next_q = _mlp(self.target_critic, self.critic_input(next_obs, next_action))
            target = reward + beta * lam + self.gamma * (next_pi * next_q).sum(-1)  # [n, B]
        q = _mlp(self.critic, self.critic_input(obs, action)).gather(-1, action.unsqueeze(-1)).squeeze(-1)
        loss_q = (q - target).pow(2).sum(0).mean()
        self.opt_critic.zero_grad(set_to_none=True)
        loss_q.backward()
        self.opt_critic.step()
        log_pi = F.log_softmax(_mlp(self.actor, obs), -1)  # [n, B, A]
        pi = log_pi.exp()
        with torch.no_grad():
            sampled = torch.multinomial(pi.reshape(-1, self.A), 1).reshape(self.n, -1)
            q_all = _mlp(self.critic, self.critic_input(obs, sampled))  # the updated critic
            advantage = q_all.gather(-1, sampled.unsqueeze(-1)).squeeze(-1) - (pi * q_all).sum(-1)
        log_prob = log_pi.gather(-1, sampled.unsqueeze(-1)).squeeze(-1)
        loss_pi = -(log_prob * (advantage + beta * lam)).mean(0).mean()
        self.opt_actor.zero_grad(set_to_none=True)
        loss_pi.backward()
        self.opt_actor.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.target_actor + self.target_critic, self.actor + self.critic, self.tau)


def _sample(n: int, obs: int, batch: int) -> TensorDict:
    agents = lambda: TensorDict({"observation": torch.randn(batch, n, obs),  # noqa: E731
                                 "lambda": torch.rand(batch, n, 1)}, [batch, n])
    current, following = agents(), agents()
    current.set("action", torch.randint(5, (batch, n)))
    following.set("reward", torch.randn(batch, n, 1))
    flags = torch.zeros(batch, 1, dtype=torch.bool)
    return TensorDict({"agents": current, "next": TensorDict({"agents": following, "done": flags,
                                                              "terminated": flags}, [batch])}, [batch])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 6])
    parser.add_argument("--batch-size", type=int, default=1024)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    from torchrl_damac.algorithms import DamacConfig, build_algorithm
    from torchrl_damac.runtime import tune_cpu_runtime

    tune_cpu_runtime()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"batch {args.batch_size}, {args.threads} thread(s), {os.cpu_count()} cores, load {load}, "
          f"torch {torch.__version__}\n")
    print("| agents | ours updates/s | plain-torch bmm updates/s | ours / plain |")
    print("|---|---|---|---|")
    for n in args.agents:
        obs = OBS_PER_AGENT.get(n, 6 * n)
        torch.manual_seed(0)
        ours = build_algorithm(DamacConfig(), n, obs, 5)
        sample = _sample(n, obs, args.batch_size)
        plain = PlainDamac(n, obs)
        o, u = sample["agents", "observation"].transpose(0, 1), sample["agents", "action"].transpose(0, 1)
        r = sample["next", "agents", "reward"].squeeze(-1).transpose(0, 1)
        o2 = sample["next", "agents", "observation"].transpose(0, 1)
        lam = sample["next", "agents", "lambda"].squeeze(-1).transpose(0, 1)
        rates = {"ours": [], "plain": []}
        for _ in range(args.repeats):
            rates["ours"].append(per_second(lambda: ours.update(sample), args.seconds))
            rates["plain"].append(per_second(lambda: plain.update(o, u, r, o2, lam), args.seconds))
        a, b = statistics.median(rates["ours"]), statistics.median(rates["plain"])
        print(f"| {n} | {a:.1f} | {b:.1f} | {a / b:.2f} |", flush=True)


if __name__ == "__main__":
    main()
