"""The CPU replay gives the same runs on every machine: its products and transcendental functions
do not depend on the BLAS kernel or numpy's vector code (l2m_jax.numerics), and the rest state
comes from the store, not from an optimisation whose end point moves with the machine
(l2m_jax.rest). Another machine is stood in for by telling OpenBLAS to use another processor's
kernels (OPENBLAS_CORETYPE) and numpy to leave out its AVX2/FMA code (NPY_DISABLE_CPU_FEATURES)."""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from l2m_jax import numerics, rest, runner
from l2m_jax.policy import load
from l2m_jax.synthesis import PACKAGE_CHECKPOINTS

REPO = Path(__file__).resolve().parent.parent
SHIPPED = sorted(PACKAGE_CHECKPOINTS.glob("*.npz"))

# stand-ins for other machines: OpenBLAS kernels of other processors; numpy without AVX2 / FMA
MACHINES = {
    "openblas Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "openblas Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy without x86-64-v3": {"NPY_DISABLE_CPU_FEATURES": "X86_V3"},
}
x86 = pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                         reason="the stand-in machines are x86-64 kernel choices")


# ------------------------------------------------------------------ the functions themselves
def test_matmul_is_the_matrix_product():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(90, 256)).astype(np.float32)
    b = rng.normal(size=256).astype(np.float32)
    for x in (rng.normal(size=90), rng.normal(size=(7, 90)), rng.normal(size=(2, 3, 90))):
        x = x.astype(np.float32)
        y = numerics.matmul(x, w, b)
        assert y.dtype == np.float32 and y.shape == x.shape[:-1] + (256,)
        np.testing.assert_allclose(y, x.astype(np.float64) @ w.astype(np.float64) + b,
                                   rtol=1e-5, atol=2e-5)
    # float64 stays float64; small k (a rotation) too
    rot = rng.normal(size=(3, 3))
    p = rng.normal(size=(5, 3))
    assert numerics.matmul(p, rot).dtype == np.float64
    np.testing.assert_allclose(numerics.matmul(p, rot), p @ rot, rtol=1e-14)
    np.testing.assert_allclose(numerics.matmul(p[0], rot), p[0] @ rot, rtol=1e-14)
    with pytest.raises(ValueError, match="do not chain"):
        numerics.matmul(np.ones(3), np.ones((4, 2)))
    with pytest.raises(ValueError, match="do not chain"):
        numerics.FixedDense(w, b)(np.ones(91, np.float32))


def test_fixed_dense_does_not_depend_on_the_order_of_summation():
    """The claim that makes it machine-independent: the float64 product it hands BLAS is exact,
    so any order of the k terms (another kernel's) gives the same bits."""
    rng = np.random.default_rng(1)
    k, n = 256, 64
    w = (rng.normal(size=(k, n)) * rng.lognormal(0, 2, size=(k, 1))).astype(np.float32)
    x = (rng.normal(size=(4, k)) * 10).astype(np.float32)
    d = numerics.FixedDense(w)
    y = d(x)
    perm = rng.permutation(k)
    assert np.array_equal(numerics.FixedDense(w[perm])(x[:, perm]), y)
    # plain float32 products do change with the order (what the kernels do to us)
    assert not np.array_equal(x @ w, x[:, perm] @ w[perm])
    # exact: the integer sum, done in Python integers, equals what BLAS gave
    s = numerics._scale(np.abs(x[0].astype(np.float64)).max(), d.bits)
    xi = np.rint(x[0].astype(np.float64) / s).astype(np.int64)
    exact = [sum(int(a) * int(c) for a, c in zip(xi, d.w_int[:, j].astype(np.int64)))
             for j in range(n)]
    assert np.array_equal(np.rint(x[0].astype(np.float64) / s) @ d.w_int, np.array(exact, float))
    # a row's result does not depend on the rows beside it, nor on coming one at a time
    assert np.array_equal(d(x[2]), y[2]) and np.array_equal(d(x[1:3]), y[1:3])
    assert d.bits == 22 and numerics.FixedDense(w[:90]).bits == 23


def test_scalar_functions_agree_with_numpy_and_keep_its_edge_values():
    x = np.linspace(-8, 8, 101)
    for ours, theirs in ((numerics.exp, np.exp), (numerics.tanh, np.tanh)):
        np.testing.assert_allclose(ours(x), theirs(x), rtol=1e-15)
        assert ours(x.astype(np.float32)).dtype == np.float32
    pos = np.linspace(1e-6, 50, 101)
    np.testing.assert_allclose(numerics.log(pos), np.log(pos), rtol=1e-15)
    np.testing.assert_allclose(numerics.power(pos, 0.618), np.power(pos, 0.618), rtol=1e-15)
    assert numerics.exp(np.array(1000.0)) == np.inf
    assert numerics.log(np.array(0.0)) == -np.inf and np.isnan(numerics.log(np.array(-1.0)))
    small = np.array([1e-300, 1e-12, 1e-3, 0.5, 20.0])
    np.testing.assert_allclose(numerics.log1p(small), np.log1p(small), rtol=1e-15)
    assert numerics.log1p(np.array(-1.0)) == -np.inf and np.isnan(numerics.log1p(np.array(-2.0)))
    edges = np.array([-np.inf, -800.0, -3.0, 0.0, 3.0, 800.0, np.inf])
    np.testing.assert_allclose(numerics.logaddexp(0.0, edges), np.logaddexp(0.0, edges), rtol=1e-15)
    assert numerics.logaddexp(-np.inf, -np.inf) == -np.inf
    assert numerics.tanh(np.zeros((2, 3))).shape == (2, 3)


# ------------------------------------------------------------------ the rest store
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_scene_starts_from_a_stored_rest(path):
    stored = [e["scene"] for e in rest.stored_holds()]
    for sc in runner.replay_scenes(load(path)):
        assert rest.scene_key(sc) in stored, (
            f"{path.name}: scene {sc.posture} / {sc.iterations}-{sc.ls_iterations} has no stored "
            f"rest activations: run tools/rest_hold.py and commit mjcf/rest_hold.json")


def test_the_stored_rest_holds_the_pose_as_a_fresh_solve_does():
    import mujoco
    from l2m_jax import scene
    entry = rest.stored_holds()[0]
    sc = next(s for s in runner.replay_scenes(load(SHIPPED[0]))
              if rest.scene_key(s) == entry["scene"])
    stored = np.asarray(entry["act"])
    assert np.array_equal(rest._hold(sc), stored)          # the replay takes the stored one
    fresh = rest.solve_hold(sc)
    model = scene.mjx_model(sc)
    idx, d, arm = scene.scene_index(model), mujoco.MjData(model), rest.arm_dofs(model)
    res = [np.abs(rest.joint_accelerations(model, d, idx.start_qpos, a, arm)).max()
           for a in (stored, fresh)]
    # the store is not stale: a solve here lands near it and holds the pose about as well
    # (solves on other machines landed up to 0.09 apart, docs/results.md item 10, session 36)
    assert np.abs(fresh - stored).max() < 0.15
    assert res[0] < 1.0 and res[0] < 2 * res[1] + 0.05, res
    # a scene the store does not hold is solved, not matched to a near one
    other = dataclasses.replace(sc, fingertip_radius=sc.fingertip_radius + 1e-4)
    assert rest.scene_key(other) not in [e["scene"] for e in rest.stored_holds()]


def test_the_store_file_is_well_formed():
    doc = json.loads(rest.HOLD_FILE.read_text())
    assert doc["format"] == "l2m-rest-hold" and doc["version"] == 1
    keys = [json.dumps(e["scene"], sort_keys=True) for e in doc["holds"]]
    assert len(keys) == len(set(keys))
    for e in doc["holds"]:
        act = np.asarray(e["act"])
        assert np.all(np.isfinite(act)) and np.all((act > 0) & (act < 1))


# ------------------------------------------------------------------ other machines
PROBE = r"""
import json, sys
import numpy as np
from l2m_jax import policy, runner
rng = np.random.default_rng(5)
w, x = rng.normal(size=(256, 256)).astype(np.float32), rng.normal(size=256).astype(np.float32)
blas = (x @ w).tobytes().hex()
tap = policy.load(sys.argv[1])
r = runner.Runner({"tap": tap, "swipe": policy.load(sys.argv[2])})
rows, state = [], None
for task in (runner.Task("tap", (10.0, -40.0), 10.0), runner.Task("tap", (-20.0, 50.0), 10.0),
             runner.Task("swipe", (0.0, 10.0), 10.0, end_mm=(0.0, 60.0))):
    traj, state, out = r.run(task, state, rng=np.random.default_rng(3))
    rows.append({"tip": traj.tip.tobytes().hex(), "act": traj.act.tobytes().hex(),
                 "steps": out.steps, "reason": out.reason})
obs = rng.normal(size=(64, tap.obs_size)).astype(np.float32)
sampled = tap.sampling(7)(obs).tobytes().hex()        # the diagnostic's draws, as in training
print(json.dumps({"blas": blas, "runs": rows, "u": r.rest_u.tobytes().hex(),
                  "sampled": sampled}))
"""


def _probe(env):
    ck = PACKAGE_CHECKPOINTS
    out = subprocess.run([sys.executable, "-c", PROBE, str(ck / "tap_normal.npz"),
                          str(ck / "swipe.npz")], capture_output=True, text=True, cwd=REPO,
                         env={**os.environ, **env}, timeout=600)
    if out.returncode != 0:
        return None, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1]), ""


@x86
def test_the_replay_gives_the_same_runs_on_other_machines():
    here, err = _probe({})
    assert here is not None, err
    differs = []
    for name, env in MACHINES.items():
        there, err = _probe(env)
        if there is None and "NPY_DISABLE_CPU_FEATURES" in env:
            continue            # this numpy cannot leave its v3 code out (a v3 baseline build)
        assert there is not None, f"{name}: {err}"
        if env.get("OPENBLAS_CORETYPE") and there["blas"] != here["blas"]:
            differs.append(name)
        assert there["u"] == here["u"], f"{name}: another rest state"
        assert there["sampled"] == here["sampled"], f"{name}: other sampled actions"
        for k, (a, b) in enumerate(zip(here["runs"], there["runs"])):
            assert (a["steps"], a["reason"]) == (b["steps"], b["reason"]), f"{name}: movement {k}"
            assert a["tip"] == b["tip"] and a["act"] == b["act"], f"{name}: movement {k} moved"
    if not differs:     # the runs agreed, but nothing was different to agree across
        pytest.skip("OpenBLAS gave the same bits under every kernel here: no stand-in machine")
