"""A trained policy's deterministic actor as an ONNX graph (needs torch and ``onnx``).

The graph is written from the actor's layers, not traced: an SB3 actor is a stack of
``Linear`` layers with ``tanh`` or ReLU between them, and each becomes one ``Gemm``
(``y = x Wᵀ + b``) and one activation. Input ``obs`` ``(batch, d_o)``, output ``action``
``(batch, d_a)``, float32 (SB3's dtype):

* observation normalisation (a residual run's ``VecNormalize``), when given:
  ``o ← clip((o − μ) / √(σ² + ε), −c, c)``;
* a student or PPO actor (``ActorCriticPolicy``): ``a = clip(W_k … σ(W_1 o + b_1) … + b_k,
  low, high)``, what ``policy.predict(obs, deterministic=True)`` returns;
* a SAC actor: ``a = low + ½ (tanh(μ(o)) + 1)(high − low)``, SAC's deterministic action.

:mod:`so3loco.policies.deployed` runs the graph with ``onnxruntime`` alone.
"""

from __future__ import annotations

import numpy as np

__all__ = ["OPSET", "actor_layers", "actor_graph"]

OPSET = 17
"""The ONNX opset the graph is written in."""


def actor_layers(actor) -> tuple[list[tuple[np.ndarray, np.ndarray, str | None]], bool]:
    """The deterministic actor of an SB3 policy as ``[(W (d_out, d_in), b (d_out,),
    activation), ...]`` and whether a ``tanh`` squashes its output (SAC).

    ``actor``: an ``ActorCriticPolicy`` (a student, PPO's policy) or SAC's ``Actor``.
    """
    import torch as th

    if hasattr(actor, "mlp_extractor"):  # ActorCriticPolicy: shared features are flattened
        modules, squashed = list(actor.mlp_extractor.policy_net) + [actor.action_net], False
    elif hasattr(actor, "latent_pi") and hasattr(actor, "mu"):  # SAC's actor
        if getattr(actor, "use_sde", False):
            raise ValueError("a SAC actor with gSDE has no plain deterministic action to export")
        modules, squashed = list(actor.latent_pi) + [actor.mu], True
    else:
        raise ValueError(f"cannot export a {type(actor).__name__}: not an SB3 actor")
    layers = []
    for module in modules:
        if isinstance(module, th.nn.Linear):
            w = module.weight.detach().cpu().numpy().astype(np.float32)
            b = module.bias.detach().cpu().numpy().astype(np.float32)
            layers.append((w, b, None))
        elif isinstance(module, (th.nn.Tanh, th.nn.ReLU)) and layers and layers[-1][2] is None:
            w, b, _ = layers[-1]
            layers[-1] = (w, b, "Tanh" if isinstance(module, th.nn.Tanh) else "Relu")
        else:
            raise ValueError(f"cannot export the layer {module!r} (Linear, Tanh and ReLU only)")
    return layers, squashed


def actor_graph(layers, squashed: bool, low, high, normalization: dict | None = None):
    """The ONNX model (``onnx.ModelProto``, checked) of the actor ``layers``
    (:func:`actor_layers`) acting in the box ``[low, high]``; ``normalization``: ``{"mean",
    "var", "epsilon", "clip"}`` of the observations, or None."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    f32 = np.float32
    inits, nodes = [], []

    def const(name: str, value) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=f32), name))
        return name

    x = "obs"
    if normalization is not None:
        scale = 1.0 / np.sqrt(np.asarray(normalization["var"]) + normalization["epsilon"])
        c = float(normalization["clip"])
        nodes += [
            helper.make_node("Sub", [x, const("obs_mean", normalization["mean"])], ["centred"]),
            helper.make_node("Mul", ["centred", const("obs_scale", scale)], ["scaled"]),
            helper.make_node("Clip", ["scaled", const("lo", -c), const("hi", c)], ["normed"]),
        ]
        x = "normed"
    for k, (w, b, activation) in enumerate(layers):
        out = f"z{k}"
        nodes.append(
            helper.make_node("Gemm", [x, const(f"W{k}", w), const(f"b{k}", b)], [out], transB=1)
        )
        if activation is not None:
            nodes.append(helper.make_node(activation, [out], [f"h{k}"]))
            out = f"h{k}"
        x = out
    low, high = np.asarray(low, dtype=f32), np.asarray(high, dtype=f32)
    if squashed:
        nodes += [
            helper.make_node("Tanh", [x], ["squashed"]),
            helper.make_node("Add", ["squashed", const("one", 1.0)], ["shifted"]),
            helper.make_node("Mul", ["shifted", const("half_span", 0.5 * (high - low))], ["s"]),
            helper.make_node("Add", ["s", const("low", low)], ["action"]),
        ]
    else:
        nodes += [
            helper.make_node("Max", [x, const("low", low)], ["above"]),
            helper.make_node("Min", ["above", const("high", high)], ["action"]),
        ]
    d_in, d_out = layers[0][0].shape[1], layers[-1][0].shape[0]
    graph = helper.make_graph(
        nodes,
        "so3loco_actor",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", d_in])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", d_out])],
        initializer=inits,
    )
    model = helper.make_model(
        graph, producer_name="so3loco", opset_imports=[helper.make_opsetid("", OPSET)]
    )
    model.ir_version = 8  # what onnxruntime of the last years reads
    onnx.checker.check_model(model)
    return model
