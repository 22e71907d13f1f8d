"""The exported policy's sampled actions: Brax's tanh-Gaussian, drawn in numpy."""

import json

import numpy as np
import pytest

from l2m_jax import policy as policy_lib
from policies import write_policy


@pytest.fixture(scope="module")
def pol(tmp_path_factory):
    path = tmp_path_factory.mktemp("pol") / "tap_normal.npz"
    return policy_lib.load(write_policy(path, hand="locked", seed=11))


def test_loc_scale_is_brax_tanh_normal(pol):
    """Same (loc, scale) as the distribution Brax's PPO trains (softplus + min_std)."""
    from brax.training import distribution
    x = policy_lib.network_output(pol.layers, pol.obs_mean, pol.obs_std,
                                  np.random.default_rng(0).normal(size=(5, pol.obs_size)))
    x[0, pol.action_size:] = 40.0           # large raw scales: softplus must not overflow
    dist = distribution.NormalTanhDistribution(pol.action_size).create_dist(x)
    loc, scale = policy_lib.loc_scale(x, pol.action_size)
    np.testing.assert_allclose(loc, dist.loc, rtol=1e-6)
    np.testing.assert_allclose(scale, dist.scale, rtol=1e-5)


def test_sampled_actions_follow_the_policy_distribution(pol):
    """At one observation, atanh of 20000 draws has the network's loc as mean and its scale as
    SD (to within 5 standard errors); the same seed draws the same actions; the deterministic
    action is tanh(loc)."""
    obs = np.random.default_rng(1).normal(size=pol.obs_size).astype(np.float32)
    loc, scale = policy_lib.loc_scale(
        policy_lib.network_output(pol.layers, pol.obs_mean, pol.obs_std, obs), pol.action_size)
    n = 20000
    sampler = pol.sampling(7)
    a = sampler(np.repeat(obs[None], n, 0))
    assert a.shape == (n, pol.action_size) and sampler.actions == "sampled"
    z = np.arctanh(np.clip(a.astype(np.float64), -1 + 1e-7, 1 - 1e-7))
    assert np.all(np.abs(z.mean(0) - loc) < 5 * scale / np.sqrt(n))
    assert np.all(np.abs(z.std(0) / scale - 1) < 5 / np.sqrt(2 * n))
    np.testing.assert_array_equal(pol.sampling(7)(np.repeat(obs[None], n, 0)), a)
    assert not np.array_equal(pol.sampling(8)(obs), pol.sampling(7)(obs))
    np.testing.assert_allclose(pol(obs), np.tanh(loc), rtol=1e-6)
    with pytest.raises(policy_lib.PolicyError, match="expects"):
        sampler(obs[:-1])


def test_an_experiment_evaluates_the_sampled_policy_when_asked(pol, tmp_path):
    """``--actions sampled`` reaches the runner's policies and is on record; the default
    evaluates the deterministic action."""
    from experiments import _common as C
    from experiments import endpoints
    ck = tmp_path / "ck"
    ck.mkdir()
    (ck / "tap_normal.npz").write_bytes(open(pol.path, "rb").read())
    args = C.parser("endpoints", "").parse_args(["--styles", "normal", "--checkpoints", str(ck)])
    assert C.runners(args)[0]["normal"].policies["tap"].actions == "deterministic"
    args.actions = "sampled"
    assert isinstance(C.runners(args)[0]["normal"].policies["tap"], policy_lib.SampledPolicy)
    for actions in ("deterministic", "sampled"):
        out = tmp_path / actions
        assert endpoints.main(["--runs", "2", "--styles", "normal", "--checkpoints", str(ck),
                               "--actions", actions, "--out", str(out)]) == 0
        doc = json.loads((out / "endpoints.json").read_text())
        assert doc["checkpoints"]["normal"]["actions"] == actions


def test_input_weight_norms_read_each_entry_of_the_layout(tmp_path):
    """Each entry's figure is the mean norm of its own rows of W0: zeroing one entry's rows
    zeroes its figure and no other, and a layout that does not cover W0 is refused."""
    path = write_policy(tmp_path / "tap_normal.npz", hand="locked", seed=3, goal_offset=True)
    pol = policy_lib.load(path)
    layout = pol.meta["obs_layout"]
    assert "goal_offset" in layout
    norms = policy_lib.input_weight_norms(pol)
    assert list(norms) == list(layout)
    start = list(layout).index("goal_offset")
    start = sum(list(layout.values())[:start])
    w = pol.layers[0][0]
    rows = np.linalg.norm(w[start:start + layout["goal_offset"]], axis=1)
    assert norms["goal_offset"] == pytest.approx(float(rows.mean()), rel=1e-6)
    w[start:start + layout["goal_offset"]] = 0.0
    after = policy_lib.input_weight_norms(pol)
    assert after["goal_offset"] == 0.0
    assert all(after[k] == pytest.approx(norms[k]) for k in layout if k != "goal_offset")
    assert all(v > 0 for k, v in after.items() if k != "goal_offset")
    pol.meta["obs_layout"] = {**layout, "extra": 2}
    with pytest.raises(policy_lib.PolicyError, match="obs_layout"):
        policy_lib.input_weight_norms(pol)


def test_input_weights_cli_writes_labelled_json(tmp_path, capsys):
    from experiments import input_weights
    a = write_policy(tmp_path / "a.npz", hand="locked", seed=1)
    b = write_policy(tmp_path / "b.npz", hand="locked", seed=2, goal_offset=True)
    out = tmp_path / "w.json"
    assert input_weights.main([f"first={a}", str(b), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data) == {"first", "b", "what"}
    assert "goal_offset" in data["b"] and "goal_offset" not in data["first"]
    assert "goal_offset" in capsys.readouterr().out
    assert input_weights.main([str(tmp_path / "missing.npz")]) == 1
    assert "not found" in capsys.readouterr().err
