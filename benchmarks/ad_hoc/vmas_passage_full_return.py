"""What a whole episode of VMAS's passage pays when every agent arrives.
``python -m benchmarks.ad_hoc.vmas_passage_full_return [NUM_STARTS]`` (default: 64)

passage's reward is 100 x the distance an agent gains towards its goal (minus collisions), so an episode in
which every agent reaches its goal without a collision returns 100 x the sum over agents of the start's
distance to the goal (the app's return sums over agents). This prints its mean, minimum and maximum over
``NUM_STARTS`` starts (VMAS draws them, seed 0): the scale against which a run's greedy return reads.
"""
from __future__ import annotations

import sys

import torch


def main(num_starts: int = 64) -> None:
    import vmas

    env = vmas.make_env("passage", num_envs=num_starts, seed=0, continuous_actions=False)
    env.reset()
    position = torch.stack([a.state.pos for a in env.agents])  # [n_agents, num_starts, 2]
    goal = torch.stack([a.goal.state.pos for a in env.agents])
    distance = torch.linalg.vector_norm(position - goal, dim=-1)
    full = 100 * distance.sum(0)  # [num_starts]: the return of an episode in which every agent arrives
    print(f"passage, {num_starts} starts: the return when every agent arrives: mean {full.mean():.0f}, "
          f"min {full.min():.0f}, max {full.max():.0f}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
