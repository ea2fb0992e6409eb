"""Small helpers shared by the environment tests: stepping a TorchRL env with given actions."""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict


def action_td(action) -> TensorDict:
    """A step input holding only ``("agents", "action")`` (any shape or dtype), batch = its first dim."""
    action = torch.as_tensor(action)
    batch = action.shape[:1]
    return TensorDict({"agents": TensorDict({"action": action}, batch_size=batch)}, batch_size=batch)


def run_injected(env, pos0, vel0, actions):
    """Step a ``num_envs=1`` env from an injected state ``pos0, vel0 [n, 2]`` with ``actions [T, n]``.

    Returns positions and velocities ``[T, n, 2]`` read from the observation (own velocity is
    ``observation[0:2]``, own position ``observation[2:4]``).
    """
    n = pos0.shape[0]
    env.reset()
    env.set_state(torch.as_tensor(pos0)[None], torch.as_tensor(vel0)[None], torch.zeros(1, n, 2))
    out_p, out_v = [], []
    for act in actions:
        obs = env.step(action_td(np.asarray(act)[None])).get(("next", "agents", "observation"))[0]
        out_v.append(obs[:, 0:2].numpy())
        out_p.append(obs[:, 2:4].numpy())
    return np.stack(out_p), np.stack(out_v)
