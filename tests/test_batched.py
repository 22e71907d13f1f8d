"""Batched synthesis on MJX (--backend mjx): the same outputs as the CPU backend's layout,
deterministic, and the same results when the runs are split over several devices."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from l2m_jax import synthesis
from policies import write_policy

ROOT = Path(__file__).resolve().parent.parent
LOG = {"format": "l2m-touchlog", "version": 1, "screen": {"width_px": 1080, "height_px": 2400},
       "episodes": [{"id": "e", "events": [{"type": "tap", "x": 540, "y": 1800},
                                           {"type": "tap", "x": 300, "y": 600}]}]}


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("b")
    write_policy(d / "tap_normal.npz", hand="locked", seed=7)
    (d / "log.json").write_text(json.dumps(LOG))
    return d


def test_mjx_backend_outputs(setup, tmp_path):
    opts = synthesis.Options(runs=4, seed=1, checkpoints=setup, backend="mjx", keep_joint_runs=2)
    synthesis.synthesize(setup / "log.json", tmp_path / "a", opts, progress=False,
                         echo=lambda s: None)
    opts_cpu = synthesis.Options(runs=4, seed=1, checkpoints=setup, workers=1, keep_joint_runs=2)
    synthesis.synthesize(setup / "log.json", tmp_path / "c", opts_cpu, progress=False,
                         echo=lambda s: None)
    a = pd.read_parquet(tmp_path / "a" / "events.parquet")
    c = pd.read_parquet(tmp_path / "c" / "events.parquet")
    assert list(a.columns) == list(c.columns) and len(a) == len(c) == 8
    z = np.load(tmp_path / "a" / "trajectories.npz")
    assert z["qpos"].shape[1] == 18 and list(z["joint_runs"]) == [0, 1]
    # same seed, same outputs
    synthesis.synthesize(setup / "log.json", tmp_path / "b", opts, progress=False,
                         echo=lambda s: None)
    pd.testing.assert_frame_equal(a, pd.read_parquet(tmp_path / "b" / "events.parquet"))


SCRIPT = r"""
import sys, json
sys.path.insert(0, "tests")
import jax, numpy as np
from l2m_jax import jax_setup, policy
jax_setup.enable_compilation_cache()
from l2m_jax.batched import BatchedRunner
from l2m_jax.runner import Task
assert jax.local_device_count() == 4
pol = policy.load(sys.argv[1])
out = {}
for n in (1, 4):
    br = BatchedRunner({"tap": pol}, devices=n)
    s = br.rest_states(jax.random.split(jax.random.PRNGKey(0), 8))
    s, trajs, outs = br.run(Task("tap", (0.0, -15.0), 10.0), s)
    out[n] = ([t.tip for t in trajs], [o.reason for o in outs])
for a, b in zip(out[1][0], out[4][0]):
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, atol=1e-5)
assert out[1][1] == out[4][1]
print("OK")
"""


def test_runs_split_over_four_devices_match_one(setup):
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(setup / "tap_normal.npz")], cwd=ROOT,
                         env=env, capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0 and "OK" in res.stdout, res.stdout[-3000:] + res.stderr[-3000:]


def test_mjx_backend_replays_at_a_chosen_solver(setup, tmp_path):
    """``BatchedRunner(solver=...)`` builds its MJX model at those solver settings (what
    ``--backend mjx --solver mujoco`` uses) and leaves the policy's trained config alone; an
    unknown entry is refused by name; without it each operator's model is at its own setting."""
    from l2m_jax import policy
    from l2m_jax.batched import BatchedRunner
    from l2m_jax.runner import MUJOCO_SOLVER
    pol = policy.load(setup / "tap_normal.npz")
    trained = dict(pol.env_config["scene"])
    opt = BatchedRunner({"tap": pol}, solver=MUJOCO_SOLVER).env.mjx_model.opt
    assert (int(opt.iterations), int(opt.ls_iterations)) == (100, 50)
    assert float(opt.tolerance) == pytest.approx(1e-8)
    assert pol.env_config["scene"] == trained
    assert (trained["iterations"], trained["ls_iterations"]) != (100, 50)
    with pytest.raises(ValueError, match="unknown entries.*'timestep'"):
        BatchedRunner({"tap": pol}, solver={"timestep": 0.001})
    # a swipe trained at 8 / 16 beside the taps at 4 / 8: each operator's MJX model its own
    swipe = policy.load(write_policy(tmp_path / "swipe.npz", hand="locked", operator="swipe",
                                     solver={"iterations": 8, "ls_iterations": 16}))
    for solver, want in ((None, {"tap": (4, 8), "swipe": (8, 16)}),
                         (MUJOCO_SOLVER, {"tap": (100, 50), "swipe": (100, 50)})):
        envs = BatchedRunner({"tap": pol, "swipe": swipe}, solver=solver).envs
        assert {op: (int(e.mjx_model.opt.iterations), int(e.mjx_model.opt.ls_iterations))
                for op, e in envs.items()} == want


def test_mjx_backend_runs_mjx_whatever_physics_the_policy_trained_on(tmp_path):
    """A policy trained with its physics on the host (``env.impl="cpu"``) replays on MJX in the
    batched backend (the impl is a compute choice, not part of the policy), unless the runner
    is asked for another."""
    from l2m_jax import policy
    from l2m_jax.batched import BatchedRunner
    path = write_policy(tmp_path / "tap_normal.npz", hand="locked", seed=3)
    pol = policy.load(path)
    pol.meta["env_config"]["impl"] = "cpu"
    br = BatchedRunner({"tap": pol})
    assert br.config.impl == "jax" and br.env._host is None
    assert pol.env_config["impl"] == "cpu"
    host = BatchedRunner({"tap": pol}, impl="cpu")
    assert host.config.impl == "cpu" and host.env._host is not None
    with pytest.raises(ValueError, match="impl"):
        BatchedRunner({"tap": pol}, impl="gpu")
