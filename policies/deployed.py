"""An exported policy run with ``onnxruntime`` alone: no torch, no stable-baselines3.

``so3loco export RUN --out DIR`` writes ``DIR/policy.onnx`` (the deterministic actor,
:mod:`so3loco.policies.export`) and ``DIR/policy.json``, what a robot needs to feed it and
use its action:

* ``env_id``, ``robot``, ``gait``, ``env_kwargs``: the task it was trained on;
* ``observation``: its size and layout (``{block: [start, stop]}``, the env's
  ``obs_layout``): proprioception, the command and the optional blocks, nothing privileged;
  ``normalization`` is folded into the graph and recorded (``mean``, ``var``, ``epsilon``,
  ``clip``) or null;
* ``action``: its size, box and mode. A student (``"grf"``) gives the contact forces
  ``f = a · f_max`` in the surface's frame, in place of the NMPC solve. A residual policy's
  action adds to the NMPC's at run time, as the env composes it
  (:mod:`so3loco.policies.residual`): ``f = f_NMPC + a · residual_scale · f_max`` in the
  force modes, joint targets or torques in the joint modes;
* ``onnx_sha256``: the graph file's hash, checked when it is loaded.

Install the runtime with ``pip install so3loco[deploy]``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

__all__ = ["FORMAT", "ONNX_FILE", "SPEC_FILE", "DeployedPolicy", "is_exported"]

FORMAT = "so3loco-policy/1"
"""The ``format`` of a ``policy.json`` this runtime reads."""
ONNX_FILE = "policy.onnx"
SPEC_FILE = "policy.json"


def is_exported(path) -> bool:
    """Whether ``path`` is a folder ``so3loco export`` wrote."""
    path = Path(path)
    return path.is_dir() and (path / SPEC_FILE).is_file() and (path / ONNX_FILE).is_file()


class DeployedPolicy:
    """``act(obs (d_o,) or (batch, d_o)) -> action (d_a,) or (batch, d_a)`` from an exported
    folder; ``spec`` is its ``policy.json``. ``ValueError`` names a folder that is not an
    export, of another format, or whose graph is not the one its spec was written with."""

    def __init__(self, folder):
        folder = Path(folder)
        if not is_exported(folder):
            raise ValueError(
                f"{str(folder)!r} is not an exported policy (no {SPEC_FILE} and {ONNX_FILE}): "
                f"write one with `so3loco export RUN --out DIR`"
            )
        try:
            spec = json.loads((folder / SPEC_FILE).read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{str(folder / SPEC_FILE)!r} is not readable JSON: {exc}") from None
        if not isinstance(spec, dict) or spec.get("format") != FORMAT:
            found = spec.get("format") if isinstance(spec, dict) else type(spec).__name__
            raise ValueError(f"{str(folder / SPEC_FILE)!r} is format {found!r}, not {FORMAT!r}")
        graph = (folder / ONNX_FILE).read_bytes()
        if hashlib.sha256(graph).hexdigest() != spec.get("onnx_sha256"):
            raise ValueError(
                f"{str(folder / ONNX_FILE)!r} is not the graph {SPEC_FILE} was written with "
                f"(its SHA-256 differs): export the run again"
            )
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = 1  # one action at a time: threads only cost
        options.inter_op_num_threads = 1
        self.spec = spec
        self._session = ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])
        self.obs_size = int(spec["observation"]["size"])
        self.action_size = int(spec["action"]["size"])
        from gymnasium import spaces

        self.observation_space = spaces.Box(-np.inf, np.inf, (self.obs_size,), np.float32)
        """The observations it acts on (as an SB3 policy's ``observation_space``)."""
        low = np.asarray(spec["action"]["low"], np.float32)
        self.action_space = spaces.Box(low, np.asarray(spec["action"]["high"], np.float32))
        """The action box it acts in."""

    def act(self, obs) -> np.ndarray:
        """The action for ``obs``: one observation or a batch of them."""
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        batch = x.reshape(1, -1) if single else x
        if batch.ndim != 2 or batch.shape[1] != self.obs_size:
            raise ValueError(f"expected observations of size {self.obs_size}, got shape {x.shape}")
        (action,) = self._session.run(["action"], {"obs": batch})
        return action[0] if single else action

    __call__ = act
