"""Exported policies: a small self-describing ``.npz`` file and numpy inference (no JAX needed).

File layout (``l2m-policy`` format, version 1):

* ``meta`` -- a JSON string: format and version, network shape and activation, observation
  layout, the full environment config the policy was trained with, package versions, and the
  training record (env steps, wall time, card, curriculum level, success);
* ``obs_mean``, ``obs_std`` -- the observation normaliser;
* ``W0, b0, W1, b1, ...`` -- the policy MLP (hidden layers swish, last layer linear, output
  ``[loc, scale]`` of a tanh-Gaussian; the deterministic action is ``tanh(loc)``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from l2m_jax import numerics

FORMAT = "l2m-policy"
VERSION = 1


class PolicyError(ValueError):
    """A policy file is missing, malformed or incompatible."""


def _swish(x, xp=np):
    """x * sigmoid(x), written with tanh so that large |x| cannot overflow."""
    return x * 0.5 * (1.0 + numerics.functions(xp).tanh(0.5 * x))


def network_output(layers, obs_mean, obs_std, obs, xp=np):
    """The raw output ``[loc, scale]`` of the exported network (normalise, swish MLP). ``layers``:
    ``(w, b)`` pairs, or for numpy :class:`~l2m_jax.numerics.FixedDense` layers made once."""
    x = (obs - obs_mean) / obs_std
    for i, layer in enumerate(layers):
        if xp is np:    # a product that is the same on every machine (l2m_jax.numerics)
            x = (layer if isinstance(layer, numerics.FixedDense)
                 else numerics.FixedDense(*layer))(x)
        else:
            w, b = layer
            x = x @ w + b
        if i < len(layers) - 1:
            x = _swish(x, xp)
    return x


def forward(layers, obs_mean, obs_std, obs, action_size: int, xp=np):
    """The exported policy network's deterministic action, ``tanh(loc)``. ``xp`` is numpy (CPU
    runner) or jax.numpy (batched synthesis)."""
    out = network_output(layers, obs_mean, obs_std, obs, xp)
    return numerics.functions(xp).tanh(out[..., :action_size])


MIN_STD = 1e-3   # Brax's NormalTanhDistribution: scale = softplus(raw) + min_std


def loc_scale(x, action_size: int, xp=np, min_std: float = MIN_STD):
    """The network output ``[loc, raw scale]`` -> the tanh-Gaussian's ``(loc, scale)``, as in
    Brax (``scale = softplus(raw) + min_std``)."""
    raw = x[..., action_size:]
    softplus = numerics.functions(xp).logaddexp(0.0, raw)    # log(1 + e^raw), overflow-free
    return x[..., :action_size], softplus + min_std


def sample_jax(layers, obs_mean, obs_std, obs, action_size: int, key, min_std: float = MIN_STD):
    """An action drawn as in training (Brax's tanh-Gaussian: ``scale = softplus(s) + min_std``),
    in JAX: for diagnostics that need the exploring policy, not the deterministic one."""
    import jax
    import jax.numpy as jnp
    loc, scale = loc_scale(network_output(layers, obs_mean, obs_std, obs, jnp), action_size,
                           jnp, min_std)
    return jnp.tanh(loc + scale * jax.random.normal(key, loc.shape))


class Policy:
    """A deterministic policy evaluated with numpy."""

    actions = "deterministic"

    def __init__(self, meta: dict, obs_mean, obs_std, layers, path: str | None = None):
        self.meta = meta
        self.obs_mean = np.asarray(obs_mean, np.float32)
        self.obs_std = np.asarray(obs_std, np.float32)
        self.layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in layers]
        self._dense = [numerics.FixedDense(w, b) for w, b in self.layers]
        self.path = path
        self.obs_size = int(meta["obs_size"])
        self.action_size = int(meta["action_size"])

    @property
    def env_config(self) -> dict:
        return self.meta["env_config"]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action(s) in [-1, 1] for observation(s) of shape (..., obs_size)."""
        return forward(self._dense, self.obs_mean, self.obs_std, self._checked(obs),
                       self.action_size)

    def _checked(self, obs) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.shape[-1] != self.obs_size:
            raise PolicyError(f"observation has {obs.shape[-1]} values; policy "
                              f"{self.path or ''} expects {self.obs_size}")
        return obs

    def sampling(self, seed) -> "SampledPolicy":
        """The same network acting as it explored in training: each action drawn from its
        tanh-Gaussian (numpy ``default_rng(seed)``). A diagnostic: evaluation and synthesis use
        the deterministic action."""
        return SampledPolicy(self.meta, self.obs_mean, self.obs_std, self.layers, self.path,
                             seed=seed)


class SampledPolicy(Policy):
    """A policy whose actions are drawn as in training, ``tanh(loc + scale * z)``, with ``z`` from
    numpy's ``default_rng(seed)`` and the arithmetic of :mod:`l2m_jax.numerics`, so that a seed
    gives the same draws on every machine."""

    actions = "sampled"

    def __init__(self, meta, obs_mean, obs_std, layers, path=None, *, seed=0):
        super().__init__(meta, obs_mean, obs_std, layers, path)
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = network_output(self._dense, self.obs_mean, self.obs_std, self._checked(obs))
        loc, scale = loc_scale(x, self.action_size)
        z = self.rng.standard_normal(loc.shape)
        return numerics.tanh(loc + scale * z).astype(np.float32)


def input_weight_norms(pol: Policy) -> dict[str, float]:
    """How much the network reads each observation entry: the mean, over the entry's inputs, of
    the L2 norm of the input's row of first-layer weights (the inputs are normalised, so the
    rows compare across entries). An entry the network ignores has rows near zero, e.g. one
    added in a fine-tune from a policy that never observed it (docs/results.md item 8)."""
    layout = pol.meta.get("obs_layout") or {}
    w = pol.layers[0][0]
    if sum(layout.values()) != w.shape[0]:
        raise PolicyError(f"{pol.path or 'policy'}: obs_layout {layout} covers "
                          f"{sum(layout.values())} inputs, the first layer has {w.shape[0]}")
    rows = np.linalg.norm(w.astype(np.float64), axis=1)
    out, start = {}, 0
    for name, size in layout.items():
        out[name] = float(rows[start:start + size].mean())
        start += size
    return out


def export(path: str | Path, normalizer, policy_params, env_config: dict, obs_layout: dict,
           record: dict | None = None) -> Path:
    """Write a policy file from Brax PPO parameters (``normalizer``, ``policy_params``)."""
    import mujoco
    import l2m_jax

    layers = policy_params["params"]
    names = sorted(layers, key=lambda k: int(k.split("_")[-1]))
    arrays = {}
    for i, name in enumerate(names):
        arrays[f"W{i}"] = np.asarray(layers[name]["kernel"], np.float32)
        arrays[f"b{i}"] = np.asarray(layers[name]["bias"], np.float32)
    obs_size = arrays["W0"].shape[0]
    action_size = arrays[f"W{len(names) - 1}"].shape[1] // 2
    mean = np.asarray(getattr(normalizer, "mean", np.zeros(obs_size)), np.float32)
    std = np.asarray(getattr(normalizer, "std", np.ones(obs_size)), np.float32)
    meta = {
        "format": FORMAT, "version": VERSION,
        "obs_size": int(obs_size), "action_size": int(action_size),
        "hidden": [int(arrays[f"W{i}"].shape[1]) for i in range(len(names) - 1)],
        "activation": "swish", "distribution": "tanh_normal",
        "obs_layout": {k: int(v) for k, v in obs_layout.items()},
        "env_config": env_config,
        "versions": {"l2m_jax": l2m_jax.__version__, "mujoco": mujoco.__version__},
        "record": record or {},
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), obs_mean=mean, obs_std=std, **arrays)
    tmp.replace(path)
    return path


def load(path: str | Path) -> Policy:
    """Load a policy file, validating its format, version and shapes."""
    path = Path(path)
    if not path.exists():
        raise PolicyError(f"policy file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            files = dict(z)
    except Exception as e:  # zip errors, truncated files, ...
        raise PolicyError(f"{path}: not a readable policy file ({e})") from e
    if "meta" not in files:
        raise PolicyError(f"{path}: no 'meta' entry; not an {FORMAT} file")
    try:
        meta = json.loads(str(files["meta"]))
    except json.JSONDecodeError as e:
        raise PolicyError(f"{path}: metadata is not valid JSON ({e})") from e
    if meta.get("format") != FORMAT:
        raise PolicyError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise PolicyError(f"{path}: {FORMAT} version {meta.get('version')}, this l2m-jax reads "
                          f"version {VERSION}")
    n = len(meta["hidden"]) + 1
    try:
        layers = [(files[f"W{i}"], files[f"b{i}"]) for i in range(n)]
    except KeyError as e:
        raise PolicyError(f"{path}: missing layer array {e}") from e
    pol = Policy(meta, files["obs_mean"], files["obs_std"], layers, str(path))
    if layers[0][0].shape[0] != pol.obs_size or layers[-1][0].shape[1] != 2 * pol.action_size:
        raise PolicyError(f"{path}: layer shapes do not match obs_size/action_size in meta")
    return pol
