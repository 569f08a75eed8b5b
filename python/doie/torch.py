"""DOIE for PyTorch agents. Importing this module imports torch; ``import doie`` does
not.

- :func:`optimistic`: ``Q+ = Q_max + k (min(Q, Q_max) - Q_max)`` (the ``min`` only
  with ``clip``), the exact float32 operations of doie's agents, differentiable
  through ``q``.
- :func:`knownness`: :meth:`doie.Knownness.knownness` on tensors (computed on the CPU
  without gradient, returned on the states' device).
"""

from __future__ import annotations

import numpy as np
import torch

from . import Knownness


def optimistic(q: torch.Tensor, k, q_max, clip: bool = True) -> torch.Tensor:
    """DOIE's blend of ``q`` towards ``q_max`` by the knownness ``k`` in [0, 1]: known
    state-actions (``k = 1``) keep ``q`` (clipped at ``q_max`` with ``clip``), unknown
    ones (``k = 0``) get ``q_max``. ``k`` and ``q_max`` broadcast against ``q`` and carry
    no gradient."""
    k = torch.as_tensor(k, dtype=q.dtype, device=q.device).detach()
    q_max = torch.as_tensor(q_max, dtype=q.dtype, device=q.device).detach()
    qc = torch.minimum(q, q_max) if clip else q
    return q_max + k * (qc - q_max)


def knownness(kn: Knownness, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The knownness of ``states (n, obs_dim)`` with ``actions (n, act_dim)`` or ``(n,
    k, act_dim)``, as a float32 tensor of shape ``(n,)`` or ``(n, k)`` on ``states``'s
    device."""
    s = states.detach().to("cpu", torch.float32).contiguous().numpy()
    a = actions.detach().to("cpu", torch.float32).contiguous().numpy()
    out = kn.knownness(s, a)
    return torch.from_numpy(np.ascontiguousarray(out)).to(states.device)
