"""A symmetry as rsl_rl's ``data_augmentation_func``.

rsl_rl's PPO (and IsaacLab's ``RslRlSymmetryCfg``) augments a minibatch with its mirrored
copies, and computes its mirror loss, through one function::

    obs_aug, actions_aug = data_augmentation_func(obs=obs, actions=actions, env=env, obs_type="policy")

which returns the batch stacked once per group element, the original first
(``[batch * order, ...]``), and ``None`` for an argument given as ``None``.
:meth:`symrl.Symmetry.rsl_rl_augmentation` makes one from a symmetry's tables; torch is
imported only when it is called.
"""

from __future__ import annotations

from typing import Any, Callable, Optional, Tuple


def augmentation(symmetry: Any) -> Callable[..., Tuple[Optional[Any], Optional[Any]]]:
    """The ``data_augmentation_func`` of ``symmetry`` (see the module's docstring)."""
    order = symmetry.order
    observation = [symmetry.observation_table(g) for g in range(order)]
    discrete = symmetry.action_kind == "discrete"
    action = [symmetry.action_table(g) for g in range(order)]
    cache: dict = {}

    def tables(torch: Any, device: Any) -> dict:
        key = str(device)
        if key not in cache:
            def gather(pairs: list) -> Tuple[Any, Any]:
                indices = torch.tensor([p[0] for p in pairs], dtype=torch.long, device=device)
                signs = torch.tensor([p[1] for p in pairs], dtype=torch.float32, device=device)
                return indices, signs

            entry = {"observation": gather(observation)}
            if discrete:
                entry["action"] = torch.tensor(action, dtype=torch.long, device=device)
            else:
                entry["action"] = gather(action)
            cache[key] = entry
        return cache[key]

    def signed(x: Any, indices: Any, signs: Any, what: str) -> Any:
        if x.dim() != 2 or x.shape[1] != indices.shape[1]:
            raise ValueError(
                f"{what} of shape {tuple(x.shape)}; the symmetry's {what} tables move "
                f"[batch, {indices.shape[1]}] tensors"
            )
        # Entry i of element g's image is signs[g, i] * x[:, indices[g, i]].
        moved = x[:, indices] * signs.to(x.dtype)  # [batch, order, n]
        return moved.transpose(0, 1).reshape(order * x.shape[0], x.shape[1])

    def data_augmentation_func(
        obs: Optional[Any] = None,
        actions: Optional[Any] = None,
        env: Any = None,
        obs_type: str = "policy",
    ) -> Tuple[Optional[Any], Optional[Any]]:
        import torch

        obs_aug = actions_aug = None
        if obs is not None:
            t = tables(torch, obs.device)
            obs_aug = signed(obs, *t["observation"], "observation")
        if actions is not None:
            t = tables(torch, actions.device)
            if discrete:
                perms = t["action"]  # [order, n]
                flat = actions.reshape(-1).long()
                moved = perms[:, flat]  # [order, batch]
                actions_aug = moved.reshape((order * flat.shape[0],) + tuple(actions.shape[1:])).to(actions.dtype)
            else:
                actions_aug = signed(actions, *t["action"], "action")
        return obs_aug, actions_aug

    data_augmentation_func.__doc__ = (
        f"rsl_rl's data_augmentation_func for a symmetry of {order} elements "
        f"({', '.join(symmetry.elements)}): the batch stacked once per element, identity first."
    )
    return data_augmentation_func
