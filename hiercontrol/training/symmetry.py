"""Left-right symmetry for rsl-rl's ``Symmetry`` extension: the mirror image of a sample.

The robot's mirror image in its sagittal plane swaps FR <-> FL and RR <-> RL; each array maps by
a signed permutation, ``sign * x[:, perm]``, built once per env from the robot's kinematics
(``Robot.joint_mirror``), Table 1's layout (``observation_mirror``) and the law's action
layout (``JointLaw.action_mirror``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from hiercontrol.policies.observation import observation_mirror
from hiercontrol.training.env import CRITIC_TERMS


@dataclass(frozen=True)
class SignedPermutation:
    """``apply(x) = sign * x[..., perm]``; an involution for a mirror."""

    perm: torch.Tensor
    sign: torch.Tensor

    @classmethod
    def of(cls, perm: np.ndarray, sign: np.ndarray, device: str = "cpu") -> SignedPermutation:
        perm, sign = np.asarray(perm), np.asarray(sign, dtype=float)
        if sorted(perm.tolist()) != list(range(len(perm))) or sign.shape != perm.shape:
            raise ValueError("a mirror needs a permutation and one sign per entry")
        return cls(torch.as_tensor(perm, device=device),
                   torch.as_tensor(sign, dtype=torch.float32, device=device))  # fmt: skip

    def apply(self, x: torch.Tensor) -> torch.Tensor:
        return x[..., self.perm] * self.sign.to(x.dtype)

    @staticmethod
    def concat(*parts: SignedPermutation) -> SignedPermutation:
        """The mirror of ``[x_1, x_2, ...]`` concatenated along the last axis."""
        perms, offset = [], 0
        for p in parts:
            perms.append(p.perm + offset)
            offset += len(p.perm)
        return SignedPermutation(torch.cat(perms), torch.cat([p.sign for p in parts]))


def mirror_maps(env) -> dict[str, SignedPermutation]:
    """The signed permutations of ``env``'s observation groups and action."""
    dev = str(env.device)
    jp, js = env.robot.joint_mirror
    a_perm, a_sign = env.law.action_mirror(jp, js)
    action = SignedPermutation.of(a_perm, a_sign, dev)
    policy = SignedPermutation.of(*observation_mirror(jp, js), dev)
    signs = np.array([s for _, term in CRITIC_TERMS for s in term])
    priv = SignedPermutation.of(np.arange(len(signs)), signs, dev)
    parts = [policy, priv, action] if env.cfg.critic_pending_action else [policy, priv]
    return {"policy": policy, "critic": SignedPermutation.concat(*parts), "action": action}


def prepare(env) -> dict[str, SignedPermutation]:
    """Build and check ``env``'s mirror maps before training starts: a law without a mirror,
    an asymmetric robot or a map that does not fit an observation group fails here, by name,
    not at the first update."""
    maps = mirror_maps(env)
    obs = env.get_observations()
    for key in obs.keys():
        if key not in maps:
            raise ValueError(f"symmetry: no mirror for the observation group {key!r}")
        if len(maps[key].perm) != obs[key].shape[1]:
            raise ValueError(f"symmetry: the mirror of {key!r} has {len(maps[key].perm)} "
                             f"entries, the group {obs[key].shape[1]}")  # fmt: skip
    env._mirror_maps = maps
    return maps


def symmetric_normalization(model: MLPModel, env) -> None:
    """Feed ``model``'s empirical normaliser each rollout batch with its mirror image, so its
    statistics are symmetric and a mirrored sample is normalised as its original would be
    (rsl-rl updates them from the rollout only)."""
    update = model.update_normalization

    def with_mirror(obs: TensorDict) -> None:
        update(augment(env, obs)[0])

    model.update_normalization = with_mirror


def augment(
    env, obs: TensorDict | None = None, actions: torch.Tensor | None = None
) -> tuple[TensorDict | None, torch.Tensor | None]:
    """rsl-rl's ``data_augmentation_func``: each batch followed by its mirror image."""
    maps = getattr(env, "_mirror_maps", None)
    if maps is None:
        maps = prepare(env)
    obs_aug = act_aug = None
    if obs is not None:
        obs_aug = obs.repeat(2)
        n = obs.batch_size[0]
        for key in obs.keys():  # prepare() checked that every group has its map
            obs_aug[key][n:] = maps[str(key)].apply(obs[key])
    if actions is not None:
        act_aug = torch.cat([actions, maps["action"].apply(actions)])
    return obs_aug, act_aug
