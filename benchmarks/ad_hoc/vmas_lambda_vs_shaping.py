"""What lambda tells a VMAS agent beyond the scenario's own reward.
``python -m benchmarks.ad_hoc.vmas_lambda_vs_shaping [SCENARIO ...]`` (default: give_way)

VMAS's navigation tasks already shape their reward by the Euclidean distance to the goal. Over the free cells
of the wall map the training app builds (its default grid, one agent diameter) from which the goal can be
reached, this prints, for each agent's goal, the Spearman rank correlation between lambda and minus that
distance (1: lambda orders the cells as the reward's shaping does, so it tells the learner nothing new), and
the share of neighbouring cells that the two rank the other way round (where lambda knows a wall the
distance does not).
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.stats import spearmanr

from torchrl_damac.integrations.vmas_task import make_vmas_task_env


def report(scenario: str) -> None:
    env = make_vmas_task_env(scenario, 1, max_steps=1, seed=0)
    env.reset()
    lam = next(t for t in env.transform if hasattr(t, "read_positions"))
    field = lam.fields[0]
    grid = field.grid
    _, goals = lam.read_positions(None)
    rows, cols = np.unravel_index(grid.free_cells, grid.shape)
    (x0, y0), h = grid.origin, grid.resolution
    centres = np.stack([x0 + (cols + 0.5) * h, y0 + (rows + 0.5) * h], -1)  # [F, 2]
    print(f"{scenario}: {len(centres)} free cells of side {h:g}")
    for agent, goal in enumerate(goals[0].cpu().numpy()):
        reach = np.isfinite(field.cost_grid(goal)[rows, cols])  # the cells an agent can reach the goal from
        values = field.lambda_grid(goal)[rows, cols][reach]
        distance = np.linalg.norm(centres[reach] - goal, axis=-1)
        r_rows, r_cols = rows[reach], cols[reach]
        rho = spearmanr(values, -distance).statistic
        # neighbouring free cells (right and up): does lambda rank the pair as the distance does?
        index = {(r, c): k for k, (r, c) in enumerate(zip(r_rows, r_cols))}
        pairs = [(k, index[(r + dr, c + dc)]) for k, (r, c) in enumerate(zip(r_rows, r_cols))
                 for dr, dc in ((0, 1), (1, 0)) if (r + dr, c + dc) in index]
        a, b = np.array(pairs).T
        disagree = np.mean(np.sign(values[a] - values[b]) != np.sign(distance[b] - distance[a]))
        print(f"  agent {agent}, goal ({goal[0]:.2f}, {goal[1]:.2f}): {int(reach.sum())} cells reach it; "
              f"Spearman(lambda, -distance) = {rho:.3f}; neighbouring pairs ranked otherwise by lambda: "
              f"{disagree:.1%} of {len(pairs)}")


if __name__ == "__main__":
    for name in sys.argv[1:] or ["give_way"]:
        report(name)
