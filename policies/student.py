"""Students: SB3 ``ActorCriticPolicy`` networks trained by behaviour cloning.

``fit_bc`` minimises the negative log-likelihood of the expert's actions under the policy's
Gaussian, ``−mean log π(a_expert | o)``, with Adam over shuffled minibatches; the policy's
mean then imitates the expert and its ``log_std`` shrinks, so PPO can start from it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy

__all__ = [
    "make_student",
    "fit_bc",
    "student_bytes",
    "load_student",
    "numpy_actor",
    "ppo_from_student",
]


def make_student(
    observation_space, action_space, net_arch=(256, 256), lr: float = 1e-3, seed: int = 0
) -> ActorCriticPolicy:
    """An MLP actor-critic over the env's spaces (tanh activations, SB3's PPO default)."""
    th.manual_seed(seed)
    return ActorCriticPolicy(
        observation_space,
        action_space,
        lr_schedule=lambda _: lr,
        net_arch=dict(pi=list(net_arch), vf=list(net_arch)),
        log_std_init=-1.0,
    )


def fit_bc(
    policy: ActorCriticPolicy,
    obs: np.ndarray,
    actions: np.ndarray,
    epochs: int = 10,
    batch_size: int = 256,
    seed: int = 0,
) -> list[float]:
    """Behaviour cloning on ``obs (n, d_o)``, ``actions (n, d_a)``; returns the epoch losses."""
    if len(obs) != len(actions) or len(obs) == 0:
        raise ValueError(
            f"need as many observations as actions (> 0), got {len(obs)}, {len(actions)}"
        )
    rng = np.random.default_rng(seed)
    o = th.as_tensor(np.asarray(obs, dtype=np.float32))
    a = th.as_tensor(np.asarray(actions, dtype=np.float32))
    losses = []
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = rng.permutation(len(o))
        total = 0.0
        for start in range(0, len(o), batch_size):
            idx = th.as_tensor(order[start : start + batch_size])
            dist = policy.get_distribution(o[idx])
            loss = -dist.log_prob(a[idx]).mean()
            policy.optimizer.zero_grad()
            loss.backward()
            policy.optimizer.step()
            total += loss.item() * len(idx)
        losses.append(total / len(o))
    policy.set_training_mode(False)
    return losses


def student_bytes(policy: ActorCriticPolicy) -> bytes:
    """The policy's file (what :func:`load_student` reads), made in memory: torch's zip
    writer reports a full disk as a ``RuntimeError``, where writing these bytes to a file
    reports the ``OSError`` (ENOSPC) it is (``so3loco.train.dagger.save_student`` writes
    them atomically)."""
    buffer = io.BytesIO()
    policy.save(buffer)
    return buffer.getvalue()


def load_student(path: str | Path) -> ActorCriticPolicy:
    return ActorCriticPolicy.load(str(path), device="cpu")


def ppo_from_student(policy: ActorCriticPolicy, env, **ppo_kwargs):
    """An SB3 ``PPO`` on ``env`` whose policy starts as the student ``policy``.

    The PPO policy gets the student's architecture (actor and critic MLPs, activation) and
    its weights, ``log_std`` included, so ``PPO.learn`` fine-tunes the imitation result.
    ``env`` must act in the student's action mode (``"grf"``) and observe raw observations
    (the student was trained without ``VecNormalize``). Other PPO settings: ``ppo_kwargs``.
    """
    from stable_baselines3 import PPO

    net_arch = dict(
        pi=[m.out_features for m in policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)],
        vf=[m.out_features for m in policy.mlp_extractor.value_net if isinstance(m, th.nn.Linear)],
    )
    if env.observation_space.shape != policy.observation_space.shape or (
        env.action_space.shape != policy.action_space.shape
    ):
        raise ValueError(
            f"the student acts on observations {policy.observation_space.shape} and actions "
            f"{policy.action_space.shape}; the env has {env.observation_space.shape} and "
            f"{env.action_space.shape}"
        )
    policy_kwargs = dict(net_arch=net_arch, activation_fn=policy.activation_fn)
    model = PPO("MlpPolicy", env, policy_kwargs=policy_kwargs, device="cpu", **ppo_kwargs)
    model.policy.load_state_dict(policy.state_dict())
    return model


def _relu(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=out)


def numpy_actor(policy: ActorCriticPolicy):
    """The deterministic actor as plain numpy, ``act(obs (d_o,)) -> (d_a,)`` in the action box.

    ``x ← σ_k(W_k x + b_k)`` layer by layer (float32, SB3's dtype), then clipped to the action
    space: the same function as ``policy.predict(obs, deterministic=True)`` (a test checks
    it) without torch's per-call overhead — what a deployed student costs per action. Each
    layer is one ``dot`` plus in-place bias and activation, so a call is a handful of numpy
    calls with no temporaries beyond one vector per layer.
    """
    steps = []  # (W.dot, b, activation or None)
    for module in list(policy.mlp_extractor.policy_net) + [policy.action_net]:
        if isinstance(module, th.nn.Linear):
            w = np.ascontiguousarray(module.weight.detach().numpy(), dtype=np.float32)
            b = module.bias.detach().numpy().astype(np.float32)
            steps.append([w.dot, b, None])
        elif isinstance(module, (th.nn.Tanh, th.nn.ReLU)) and steps and steps[-1][2] is None:
            steps[-1][2] = np.tanh if isinstance(module, th.nn.Tanh) else _relu
        else:
            raise ValueError(f"numpy_actor does not know the layer {module!r}")
    steps = [tuple(s) for s in steps]
    low = policy.action_space.low.astype(np.float32)
    high = policy.action_space.high.astype(np.float32)

    def act(obs):
        x = np.asarray(obs, dtype=np.float32)
        for dot, b, activation in steps:
            x = dot(x)
            x += b
            if activation is not None:
                activation(x, out=x)
        np.maximum(x, low, out=x)
        return np.minimum(x, high, out=x)

    return act
