"""MLP policy (Sec. 2.2.2: 256-256-128-128 ELU, running-mean input normalisation).

Built from rsl-rl's own modules with the attribute names of ``rsl_rl.models.MLPModel``, so an
rsl-rl checkpoint's ``actor_state_dict`` loads as it is.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import torch
from rsl_rl.modules import MLP, EmpiricalNormalization

from hiercontrol.interfaces import Policy
from hiercontrol.policies.observation import OBS_DIM

HIDDEN_DIMS = (256, 256, 128, 128)


class MLPPolicy(Policy, torch.nn.Module):
    """Deterministic actor: normalise, MLP, clip to [-1, 1]."""

    def __init__(
        self,
        action_dim: int,
        obs_dim: int = OBS_DIM,
        hidden_dims: Sequence[int] = HIDDEN_DIMS,
        activation: str = "elu",
    ):
        torch.nn.Module.__init__(self)
        if action_dim <= 0 or obs_dim <= 0:
            raise ValueError(
                f"MLPPolicy needs positive sizes, got obs {obs_dim}, action {action_dim}"
            )
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.obs_normalizer = EmpiricalNormalization(obs_dim)
        self.mlp = MLP(obs_dim, action_dim, list(hidden_dims), activation)
        self.eval()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.clamp(self.mlp(self.obs_normalizer(obs)), -1.0, 1.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self._act(self.forward, obs)

    def _act(self, forward, obs: np.ndarray) -> np.ndarray:
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(
                f"MLPPolicy.act: obs must have shape (N, {self.obs_dim}), got {obs.shape}"
            )
        with torch.no_grad():
            out = forward(torch.from_numpy(obs.astype(np.float32, copy=False)))
        return out.numpy().astype(np.float64)

    def traced(self) -> TracedMLPPolicy:
        """This policy, its forward pass traced by TorchScript (:class:`TracedMLPPolicy`)."""
        return TracedMLPPolicy(self)

    def load_actor_state_dict(self, state: dict) -> None:
        """Load an rsl-rl ``MLPModel`` state dict (the distribution's std is not needed)."""
        state = {k: v for k, v in state.items() if not k.startswith("distribution")}
        if "obs_normalizer._mean" not in state:
            raise ValueError("checkpoint actor has no obs_normalizer: train with obs_normalization")
        w0 = state.get("mlp.0.weight")
        if w0 is None or tuple(w0.shape) != (self.mlp[0].out_features, self.obs_dim):
            got = None if w0 is None else tuple(w0.shape)
            raise ValueError(
                f"checkpoint first layer {got} does not fit obs_dim {self.obs_dim} "
                f"and hidden {self.mlp[0].out_features}"
            )
        try:
            self.load_state_dict(state, strict=True)
        except RuntimeError as e:
            raise ValueError(f"checkpoint does not fit this MLPPolicy: {e}") from e

    @classmethod
    def from_checkpoint_dict(
        cls, ckpt: dict, action_dim: int, source: str = "checkpoint", **kwargs
    ) -> MLPPolicy:
        """The actor of a loaded rsl-rl ``OnPolicyRunner`` checkpoint (the dict ``torch.load``
        gives; :func:`hiercontrol.deploy.load_mlp_policy` reads the file). ``source`` names it
        in errors."""
        if not isinstance(ckpt.get("actor_state_dict"), dict):
            raise ValueError(f"{source}: not an rsl-rl checkpoint (no 'actor_state_dict')")
        policy = cls(action_dim, **kwargs)
        policy.load_actor_state_dict(ckpt["actor_state_dict"])
        return policy


class TracedMLPPolicy(Policy):
    """An :class:`MLPPolicy` whose forward pass runs as a TorchScript trace: the same kernels and
    the same actions, bit for bit, in one call into C++. That call takes Python's GIL once per
    inference where the modules take it at every layer, so a policy thread beside a 1 kHz loop
    neither waits for the loop's GIL nor takes it from the loop between layers (and at batch 1
    it is about twice as fast). It shares the weights of the policy it traced."""

    def __init__(self, policy: MLPPolicy):
        self.policy, self.obs_dim, self.action_dim = policy, policy.obs_dim, policy.action_dim
        with torch.no_grad(), warnings.catch_warnings():
            # TorchScript is deprecated in this torch (2.13), yet still the one way to a forward
            # pass without Python between the layers that keeps eager's kernels (and actions)
            warnings.simplefilter("ignore", DeprecationWarning)
            self._forward = torch.jit.trace(policy, torch.zeros(1, policy.obs_dim))

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy._act(self._forward, obs)

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        self.policy.reset(env_ids)
