"""The rest state: the start pose, and the muscle control that holds it.

The reference resets the relative control state to ``u = 0`` (excitation 0.076) for every
driven muscle. In that state the start pose is far from equilibrium: the masked hand muscles
(excitation 0.8) and gravity swing the fingertip ~8 cm in the first 100 ms, and every episode
starts with a fall the policy must first learn to catch. ``rest_control="hold"`` (our default,
see docs/training.md) instead starts from the activations that best hold the start pose still:
a static optimisation, solved once per scene, minimising the joint accelerations of the arm
(hand joints excluded: they rest against their limits) with a small activation penalty.
``rest_control="zero"`` gives the reference behaviour.

The optimisation stops short of convergence (a flat optimum: 35 muscles hold 7 joints), and
where it stops depends on the BLAS kernels of the machine it runs on: two machines found
activations up to 0.09 apart, and so started every run from another rest state (docs/results.md
item 10, session 36). So the solutions for the shipped policies' scenes are solved once and
stored in ``mjcf/rest_hold.json`` (``tools/rest_hold.py`` writes it); a scene that is not stored
is solved on the spot.
"""

from __future__ import annotations

import dataclasses
import functools
import json

import mujoco
import numpy as np
from scipy.optimize import least_squares

from l2m_jax import control, scene

ACT_BOUNDS = (0.001, 0.92)      # the control map reaches (0.0006, 0.924)


def arm_dofs(model) -> np.ndarray:
    """Degrees of freedom of the arm: all but the hand's (which rest against their limits in
    the full model; the hand-locked model has none)."""
    hand = set()
    for n in scene.HAND_JOINTS:
        for cand in (n, n + "_r"):
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, cand)
            if j >= 0:
                hand.add(int(model.jnt_dofadr[j]))
    return np.array([i for i in range(model.nv) if i not in hand])


def joint_accelerations(model, data, qpos, act, dofs) -> np.ndarray:
    """Accelerations of ``dofs`` with the body still (qvel = 0) in ``qpos`` with muscle
    activations ``act``: gravity, passive and muscle forces, constraints (MuJoCo forward
    dynamics in ``data``). Zero means the posture is held."""
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    data.act[:] = act
    mujoco.mj_forward(model, data)
    return data.qacc[dofs].copy()


HOLD_FILE = scene.MJCF_DIR / "rest_hold.json"


def scene_key(cfg: scene.SceneConfig) -> dict:
    """A scene config as the JSON the store keeps it in (every field: any of them may move the
    solution)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


@functools.lru_cache(maxsize=1)
def stored_holds() -> tuple:
    """The stored hold activations, ``({"scene": scene_key, "act": [nu floats]}, ...)``."""
    if not HOLD_FILE.exists():
        return ()
    with open(HOLD_FILE) as f:
        doc = json.load(f)
    if doc.get("format") != "l2m-rest-hold" or doc.get("version") != 1:
        raise ValueError(f"{HOLD_FILE}: not an l2m-rest-hold version 1 file")
    return tuple(doc["holds"])


@functools.lru_cache(maxsize=8)
def _hold(cfg: scene.SceneConfig) -> np.ndarray:
    key = scene_key(cfg)
    for entry in stored_holds():
        if entry["scene"] == key:
            return np.asarray(entry["act"], np.float64)
    return solve_hold(cfg)


def solve_hold(cfg: scene.SceneConfig) -> np.ndarray:
    """The activations that best hold the start pose still (module docstring), solved here."""
    model = scene.mjx_model(cfg)
    idx = scene.scene_index(model)
    d = mujoco.MjData(model)
    arm = arm_dofs(model)
    act0 = control.control_map(control.initial_u(idx.masked, idx.mask_u))
    free = idx.free_actuators

    def residual(x):
        act = act0.copy()
        act[free] = x
        return np.concatenate([joint_accelerations(model, d, idx.start_qpos, act, arm) / 10.0,
                               0.05 * x])

    sol = least_squares(residual, act0[free], bounds=ACT_BOUNDS, diff_step=1e-3, max_nfev=200)
    act = act0.copy()
    act[free] = sol.x
    return act


def rest_u(cfg: scene.SceneConfig, mode: str = "hold") -> np.ndarray:
    """Relative control state at rest (one value per actuator; masked muscles at their value)."""
    idx = scene.scene_index(scene.mjx_model(cfg))
    if mode == "zero":
        return control.initial_u(idx.masked, idx.mask_u).astype(np.float32)
    if mode != "hold":
        raise ValueError(f"rest_control must be 'hold' or 'zero', not {mode!r}")
    return control_state(_hold(cfg), idx.masked, idx.mask_u)


def control_state(act: np.ndarray, masked: np.ndarray, mask_u: np.ndarray) -> np.ndarray:
    """Relative control state ``u`` whose excitation is ``act`` (so the activations are at
    their steady state), the masked muscles at their fixed ``mask_u``: the rest pose's, and a
    start posture's (l2m_jax.starts)."""
    u = control.inverse_control_map(np.clip(act, *ACT_BOUNDS))
    return np.where(masked, mask_u, u).astype(np.float32)
