"""The shipped checkpoints: each loads in the CPU runner, is named for what it was trained on,
performs its operator, and has its training state beside it to resume from."""

import json
import tarfile

import jax
import numpy as np
import pytest

from l2m_jax import policy
from l2m_jax.runner import Runner, Task
from l2m_jax.synthesis import PACKAGE_CHECKPOINTS, checkpoint_name

SHIPPED = sorted(PACKAGE_CHECKPOINTS.glob("*.npz"))
# training state (checkpoints/training/RUN.tar.gz, a run directory RUN/) of each policy
RUN_OF = {"tap_normal.npz": "tap_normal52c", "tap_fast.npz": "tap_fast47n",
          "tap_accurate.npz": "tap_accurate47n", "tap_normal_handheld.npz": "tap_handheld45",
          "swipe.npz": "swipe_jlpast"}


def test_the_five_operators_ship():
    assert {p.name for p in SHIPPED} == set(RUN_OF)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_checkpoint_is_named_for_its_training_and_performs(path):
    pol = policy.load(path)
    cfg = pol.env_config
    style = cfg["reward"]["style"] if cfg["operator"] == "tap" else None
    assert checkpoint_name(cfg["operator"], style, cfg["scene"]["posture"]) == path.name
    rec = pol.meta["record"]
    assert rec["env_steps"] > 1e7 and rec["device"]
    runner = Runner({cfg["operator"]: pol})
    if cfg["operator"] == "tap":
        # without motor noise, a 14 mm button in the middle of the screen is hit
        traj, _, out = runner.run(Task("tap", (0.0, 0.0), 14.0), noise_on=False)
        assert out.success and out.reason == "success"
    else:
        traj, _, out = runner.run(Task("swipe", (0.0, 20.0), 16.0, end_mm=(0.0, -20.0)),
                                  noise_on=False)
        assert out.first_down_step is not None            # it reaches the screen
    assert np.all(np.isfinite(traj.tip)) and traj.t.size == out.steps


@pytest.mark.parametrize("name", sorted(RUN_OF), ids=str)
def test_training_state_ships_beside_the_policy(name):
    run = RUN_OF[name]
    path = PACKAGE_CHECKPOINTS / "training" / f"{run}.tar.gz"
    with tarfile.open(path) as tar:
        names = tar.getnames()
        cfg = json.load(tar.extractfile(f"{run}/config.json"))
    steps = {n.split("/")[2] for n in names if n.startswith(f"{run}/checkpoints/")
             and n.count("/") >= 2}
    assert len(steps) == 1, f"{path}: expected the latest checkpoint only, found {sorted(steps)}"
    meta = policy.load(PACKAGE_CHECKPOINTS / name).env_config
    assert cfg["env"]["operator"] == meta["operator"]
    assert cfg["env"]["scene"]["posture"] == meta["scene"]["posture"]
    assert cfg["env"]["reward"]["style"] == meta["reward"]["style"]


def _resumed_configs(cfg: dict):
    """The env and PPO configs of ``--resume`` with a saved run's own options (its
    config.json, ``cfg``)."""
    from l2m_jax.train import run as run_lib
    operator = cfg["env"]["operator"]
    return run_lib.configs(operator,
                           run_lib.parser(operator).parse_args(cfg["argv"][1:] + ["--resume"]))


@pytest.mark.parametrize("name", sorted(RUN_OF), ids=str)
def test_resuming_a_shipped_run_needs_its_own_options(name):
    from l2m_jax.train import run as run_lib
    run = RUN_OF[name]
    with tarfile.open(PACKAGE_CHECKPOINTS / "training" / f"{run}.tar.gz") as tar:
        cfg = json.load(tar.extractfile(f"{run}/config.json"))
    operator = cfg["env"]["operator"]
    env_cfg, _ = _resumed_configs(cfg)
    # with them, nothing changes but entries the config gained after the run was saved
    changes = run_lib.resume_changes(cfg["env"], env_cfg.to_dict())
    assert all(": '<absent>' -> " in c for c in changes), changes
    # the same leg with the defaults in place of the run's options trains another policy
    bare = run_lib.parser(operator).parse_args(["--resume", "--hand", "locked"])
    env_bare, _ = run_lib.configs(operator, bare)
    env_bare.scene.posture = "handheld" if cfg["env"]["scene"]["posture"] == "flat" else "flat"
    with pytest.raises(ValueError, match="scene.posture"):
        run_lib.resume_changes(cfg["env"], env_bare.to_dict())


@pytest.mark.parametrize("name", sorted(RUN_OF), ids=str)
def test_a_shipped_training_state_restores_into_the_trainer(name, tmp_path):
    """`--resume` of a shipped run with today's trainer: its checkpoint restores into the
    training state the trainer builds (parameters, Adam's moments, the schedule's update count,
    normaliser), and its policy is the one shipped beside it."""
    from l2m_jax import env as env_lib
    from l2m_jax.train import checkpoint as ckpt
    from l2m_jax.train import ppo
    run = RUN_OF[name]
    with tarfile.open(PACKAGE_CHECKPOINTS / "training" / f"{run}.tar.gz") as tar:
        tar.extractall(tmp_path, filter="data")
    env_cfg, ppo_cfg = _resumed_configs(json.loads((tmp_path / run / "config.json").read_text()))
    trainer = ppo.Trainer(env_lib.TouchEnv(env_cfg), ppo_cfg)
    state, meta = ckpt.restore(ckpt.manager(tmp_path / run / "checkpoints"),
                               trainer.init_state(0))
    assert int(state.iteration) == int(meta["iterations"]) > 0
    assert int(state.opt_state[1][1].count) == int(meta["iterations"]) * \
        ppo.updates_per_iteration(ppo_cfg)
    shipped = policy.load(PACKAGE_CHECKPOINTS / name)
    if int(meta["iterations"]) != shipped.meta["record"]["iterations"]:
        # a state trained on past its shipped policy (checkpoints/README.md: tap_fast since
        # session 13); the policy it was exported from is in the git history
        assert int(meta["iterations"]) > shipped.meta["record"]["iterations"]
        return
    obs = np.random.default_rng(0).normal(size=(16, trainer.env.observation_size)) * 2
    act = trainer.make_policy((state.normalizer, state.params.policy), deterministic=True)
    np.testing.assert_allclose(shipped(obs), np.asarray(act(obs, jax.random.PRNGKey(0))[0]),
                               atol=2e-5)
