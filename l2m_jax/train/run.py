"""Command-line training runs: ``python -m experiments.train_tap`` / ``train_swipe``.

Builds the environment and PPO configs from defaults, the operator's options and ``--set``
overrides, trains with :func:`l2m_jax.train.ppo.train`, and keeps ``<run_dir>/policy.npz``
(the exported policy, :mod:`l2m_jax.policy`) current at every checkpoint.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

OVERRIDE_HELP = ("override a config entry, e.g. --set env.reward.w_jerk=2 --set ppo.learning_rate=1e-4 "
                 "(values are parsed as JSON where possible); repeatable")


def parser(operator: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=f"python -m experiments.train_{operator}",
        description=f"Train the {operator} motor operator with Brax PPO on MJX.")
    if operator == "tap":
        p.add_argument("--style", choices=("fast", "normal", "accurate"), default="normal",
                       help="tap style: the wrong-contact weight 10 / 20 / 30 (default normal)")
    p.add_argument("--posture", choices=("flat", "handheld"), default="flat",
                   help="phone flat on the table, or handheld (tilted 33 degrees)")
    p.add_argument("--hand", choices=("full", "locked"), default="full",
                   help="full 63-muscle arm, or hand joints locked in the pointing posture")
    p.add_argument("--run-dir", type=Path, default=None,
                   help="where checkpoints, metrics.csv and policy.npz go (default runs/<name>)")
    p.add_argument("--init", type=Path, default=None,
                   help="start from this run's latest checkpoint (a run dir) to fine-tune")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument("--lr-from-here", nargs="?", const="last", default=None, metavar="LR",
                   help="with --resume: start this leg at LR (default: the rate the last leg's "
                        "schedule reached) and decay it linearly to ppo.min_learning_rate over "
                        "the rest of --total-steps, instead of the whole run's schedule, which "
                        "restarts high when --total-steps is raised")
    p.add_argument("--level", type=int, default=None,
                   help="start at this curriculum level (also when resuming)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=None, help="parallel environments")
    p.add_argument("--total-steps", type=float, default=None, help="environment steps in all")
    p.add_argument("--devices", type=int, default=None,
                   help="local devices (GPUs) to train on, data-parallel (default: all)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop (with a checkpoint) after this many minutes of wall time")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=OVERRIDE_HELP)
    p.add_argument("--cpu-small", action="store_true",
                   help="a CPU-sized configuration (16 envs) for smoke tests")
    return p


def _parse_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def apply_overrides(env_cfg, ppo_cfg, items) -> None:
    for item in items:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        root, _, rest = key.partition(".")
        target = {"env": env_cfg, "ppo": ppo_cfg}.get(root)
        if target is None or not rest:
            raise SystemExit(f"--set {key}: keys start with 'env.' or 'ppo.'")
        *path, leaf = rest.split(".")
        node = target
        for part in path:
            if part not in node:
                raise SystemExit(f"--set {key}: no entry {part!r}")
            node = node[part]
        if leaf not in node:
            raise SystemExit(f"--set {key}: no entry {leaf!r} (known: {sorted(node.keys())})")
        v = _parse_value(value)
        if isinstance(v, list):
            v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        node[leaf] = v


def configs(operator: str, args):
    from l2m_jax import env as env_lib
    from l2m_jax.train import ppo

    env_cfg = env_lib.default_config()
    env_cfg.operator = operator
    env_cfg.scene.posture = args.posture
    env_cfg.scene.hand = args.hand
    if operator == "tap":
        env_cfg.reward.style = args.style
    ppo_cfg = ppo.default_config()
    if args.cpu_small:
        ppo_cfg.update(dict(num_envs=16, batch_size=16, num_minibatches=2, unroll_length=10,
                            num_updates_per_batch=2, policy_hidden=(64, 64),
                            value_hidden=(64, 64), log_every_s=0.0, curriculum_window=64))
        env_cfg.curriculum.min_episodes = 16
    ppo_cfg.seed = args.seed
    if args.num_envs is not None:
        ppo_cfg.num_envs = args.num_envs
    if args.total_steps is not None:
        ppo_cfg.total_steps = int(args.total_steps)
    apply_overrides(env_cfg, ppo_cfg, args.set)
    return env_cfg, ppo_cfg


def _progress(row: dict) -> None:
    print(f"[{row['wall_time']:8.1f}s] steps {row['env_steps']:>12,d}  "
          f"{row['steps_per_s']:>9,.0f}/s  success {row['success_rate']:.3f} "
          f"(window {row['window_success']:.3f})  err/succ {row['errors_per_success']:.2f}  "
          f"MT {row['movement_time_s']:.3f}s  level {row['level']} stage {row['stage']}  "
          f"return {row['mean_return']:.1f}  nonfinite {row['nonfinite']}  "
          f"past range {row['past_range']:.3f} ({row['range_excess_deg']:.1f} deg)"
          + (f"  limit ends {row['limit_end_rate']:.3f}"      # env.reward.end_at_limit
             if row.get("limit_end_rate", 0.0) > 0.0 else ""),
          flush=True)


def main(operator: str, argv=None) -> int:
    args = parser(operator).parse_args(argv)
    command = sys.argv if argv is None else [f"experiments.train_{operator}", *argv]
    from l2m_jax import jax_setup
    jax_setup.enable_compilation_cache()
    import jax
    from l2m_jax import env as env_lib
    from l2m_jax.train import checkpoint as ckpt_lib
    from l2m_jax.train import ppo

    env_cfg, ppo_cfg = configs(operator, args)
    name = operator if operator == "swipe" else f"tap_{args.style}"
    if args.posture != "flat":
        name += f"_{args.posture}"
    run_dir = args.run_dir or Path("runs") / name
    if args.resume and not (run_dir / "checkpoints").exists():
        print(f"error: --resume: no checkpoints in {run_dir}", file=sys.stderr)
        return 2
    legs, init_lineage = [], []
    prev = saved_config(run_dir) if args.resume else None
    if prev is not None:
        try:
            changed = resume_changes(prev["env"], env_cfg.to_dict())
        except ValueError as e:
            print(f"error: --resume {run_dir}: {e}; the run's own options were: "
                  f"{' '.join(prev.get('argv', [])[1:])}", file=sys.stderr)
            return 2
        for line in changed:
            print(f"note: since the last leg, env.{line}", flush=True)
        legs = prev.get("legs", [prev.get("argv", [])])
        init_lineage = prev.get("init_lineage", [])
    if args.lr_from_here is not None:
        try:
            begin, lr = lr_from_here(run_dir, prev, ppo_cfg, args.lr_from_here, args.resume)
        except ValueError as e:
            print(f"error: --lr-from-here: {e}", file=sys.stderr)
            return 2
        print(f"note: the learning rate goes on from {lr:.3g} at update {begin:,} and decays "
              f"to {ppo_cfg.min_learning_rate:.3g} at update {ppo.total_updates(ppo_cfg):,}",
              flush=True)
    init_params = None
    if args.init is not None:
        init_params, init_steps = load_params(args.init, env_cfg, ppo_cfg)
        init_lineage = lineage(args.init, until_steps=init_steps)
    env = env_lib.TouchEnv(env_cfg, worlds=ppo_cfg.num_envs)
    print(f"l2m-jax training {name}: {env.action_size} driven muscles, obs {env.observation_size}, "
          f"{ppo_cfg.num_envs} envs on {args.devices or jax.local_device_count()} x "
          f"{jax.devices()[0].device_kind} ({jax.default_backend()}), "
          f"run dir {run_dir}", flush=True)
    steps_per_iter = ppo.steps_per_iteration(ppo_cfg)
    print(f"compiling the training iteration ({steps_per_iter:,} env steps each); the first line "
          f"comes after it (minutes on a CPU, where MJX runs ~750 env steps/s)", flush=True)
    (Path(run_dir)).mkdir(parents=True, exist_ok=True)
    ckpt_lib.write_json(Path(run_dir) / "config.json",
                        {"env": env_cfg.to_dict(), "ppo": ppo_cfg.to_dict(),
                         "argv": command, "legs": legs + [command],
                         "init_lineage": init_lineage,
                         "device": jax.devices()[0].device_kind})

    def on_checkpoint(trainer, ts, summary):
        export_run_policy(run_dir, env, trainer, ts, summary)

    out = ppo.train(env, ppo_cfg, run_dir, resume=args.resume, init_params=init_params,
                    progress=_progress,
                    max_seconds=args.max_minutes * 60 if args.max_minutes else None,
                    on_checkpoint=on_checkpoint, level=args.level, devices=args.devices)
    print(f"done: {out['env_steps']:,} env steps, level {out['level']}, "
          f"finished={out['finished']}; policy at {Path(run_dir) / 'policy.npz'}", flush=True)
    return 0


# What a run *is*: a resumed leg that changes one of these trains another policy under the same
# name (e.g. `--resume` without the run's `--style accurate`), so it is refused.
IDENTITY_KEYS = ("operator", "reward.", "scene.posture", "scene.hand", "ctrl_dt", "sim_dt",
                 "obs_time", "obs_control", "obs_goal_offset", "episode_seconds")
# entries added to the config after runs were saved, and what a run without them trained with
ABSENT_MEANS = {"obs_goal_offset": False, "reward.end_on_wrong_touch": False, "naconmax": None,
                "reward.w_joint_limit": 0.0, "reward.limit_margin_deg": 5.0,
                "reward.end_at_limit": None, "reward.end_past_range_deg": None,
                "reward.w_posture_guide": 0.0, "reward.guide_scale_deg": 30.0,
                "reward.guide_postures": None, "reward.guide_sigma_mm": 10.0,
                "reward.guide_chained_only": True}


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def resume_changes(before: dict, after: dict) -> list[str]:
    """The env config entries that differ between a run's last leg and this one, as
    ``"key: old -> new"`` lines. Raises ValueError naming them if one defines the run
    (:data:`IDENTITY_KEYS`); other changes (curriculum, physics settings) are allowed and shown."""
    a = {**ABSENT_MEANS, **_flat(json.loads(json.dumps(before)))}
    b = {**ABSENT_MEANS, **_flat(json.loads(json.dumps(after)))}
    lines, identity = [], []
    for key in sorted(set(a) | set(b)):
        if a.get(key, "<absent>") != b.get(key, "<absent>"):
            line = f"{key}: {a.get(key, '<absent>')!r} -> {b.get(key, '<absent>')!r}"
            lines.append(line)
            if any(key == k or (k.endswith(".") and key.startswith(k)) for k in IDENTITY_KEYS):
                identity.append(line)
    if identity:
        raise ValueError("this leg would train a different policy: " + "; ".join(identity))
    return lines


# PPO entries that fix how many optimizer updates an iteration makes and how many env steps it
# takes: the updates a run has done are counted with them
UPDATE_GEOMETRY = ("num_envs", "unroll_length", "batch_size", "num_minibatches",
                   "num_updates_per_batch")


def lr_from_here(run_dir, prev: dict | None, ppo_cfg, value: str, resume: bool):
    """Set ``ppo_cfg`` so that a resumed leg's learning rate starts at ``value`` (a number, or
    ``"last"``: where the last leg's schedule, ``prev["ppo"]``, had got to) at the updates done so
    far, and decays linearly to ``min_learning_rate`` at the new ``total_steps``. Returns
    ``(updates done, starting rate)``; raises ValueError naming what stands in the way."""
    from ml_collections import config_dict

    from l2m_jax.train import checkpoint as ckpt_lib
    from l2m_jax.train import ppo

    if not resume:
        raise ValueError("it continues a run: use it with --resume")
    if prev is None:
        raise ValueError(f"{Path(run_dir) / 'config.json'} is missing, so the last leg's "
                         f"schedule is unknown")
    before = prev["ppo"]
    changed = [f"{k}: {before.get(k)} -> {ppo_cfg[k]}" for k in UPDATE_GEOMETRY
               if before.get(k) != ppo_cfg[k]]
    if changed:
        raise ValueError(f"the batch settings differ from the last leg's ({'; '.join(changed)}), "
                         f"so the updates done cannot be counted")
    iterations = ckpt_lib.manager(Path(run_dir) / "checkpoints").latest_step()
    if iterations is None:
        raise ValueError(f"no checkpoint in {Path(run_dir) / 'checkpoints'}")
    begin = int(iterations) * ppo.updates_per_iteration(ppo_cfg)
    if value == "last":
        last = config_dict.ConfigDict({**ppo.default_config().to_dict(), **before})
        lr = float(ppo.learning_rate_schedule(last)(begin))
    else:
        try:
            lr = float(value)
        except ValueError:
            raise ValueError(f"{value!r} is not a learning rate") from None
        if not lr > 0:
            raise ValueError(f"{value!r} is not a positive learning rate")
    if begin >= ppo.total_updates(ppo_cfg):
        raise ValueError(f"the run has done {begin:,} updates, all that --total-steps "
                         f"{ppo_cfg.total_steps:,} allows: raise --total-steps")
    ppo_cfg.learning_rate, ppo_cfg.lr_decay_begin = lr, begin
    return begin, lr


def export_run_policy(run_dir, env, trainer, ts, summary) -> Path:
    import jax
    from l2m_jax import policy as policy_lib
    normalizer, pol = jax.device_get(trainer.policy_params(ts))
    record = {k: v for k, v in summary.items() if isinstance(v, (int, float, str, bool))}
    record["device"] = jax.devices()[0].device_kind
    record["lineage"] = lineage(run_dir, until_steps=record.get("env_steps"))
    return policy_lib.export(Path(run_dir) / "policy.npz", normalizer, pol,
                             env.config.to_dict(), env._layout, record)


def saved_config(run_dir) -> dict | None:
    """The ``config.json`` a run saved (env, ppo, argv, legs), or None if it has none."""
    path = Path(run_dir) / "config.json"
    return json.loads(path.read_text()) if path.exists() else None


def lineage(run_dir, until_steps=None) -> list[dict]:
    """How a run's policy was made: every training leg in order, those of the run it was
    fine-tuned from (``--init``, recursively) first. Each entry: ``run`` (its run directory),
    ``command`` (the leg's arguments, as typed) and, for the last leg of an ``--init`` source,
    ``until_steps`` (its env steps when it was taken up; later legs of that run are not part of
    the policy). A run without a saved config reads as one leg of unknown command."""
    saved = saved_config(run_dir)
    if saved is None:
        return [{"run": str(run_dir), "command": None, "until_steps": until_steps}]
    legs = [{"run": str(run_dir), "command": list(leg[1:])}
            for leg in saved.get("legs", [saved.get("argv", [])])]
    if until_steps is not None:
        legs[-1]["until_steps"] = int(until_steps)
    return list(saved.get("init_lineage", [])) + legs


def init_networks_match(run: Path, ppo_cfg) -> None:
    """Refuse, naming both, an ``--init`` run whose network sizes differ from this leg's (the
    restore would otherwise fail deep in orbax with a shape error)."""
    saved = (saved_config(run) or {}).get("ppo", {})   # none: the restore checks shapes
    keys = [k for k in ("policy_hidden", "value_hidden")
            if k in saved and list(saved[k]) != list(ppo_cfg[k])]
    if keys:
        diffs = "; ".join(f"ppo.{k}: {list(saved[k])} there, {list(ppo_cfg[k])} here" for k in keys)
        sets = " ".join(f"--set ppo.{k}={json.dumps(list(saved[k]), separators=(',', ':'))}"
                        for k in keys)
        raise SystemExit(f"--init {run}: its networks differ from this leg's ({diffs}); "
                         f"set them to the run's: {sets}")


def load_params(run: Path, env_cfg, ppo_cfg):
    """((normalizer, policy, value), env steps) from the latest checkpoint of another run
    (fine-tuning). If this leg observes more than that run did (entries appended to its layout,
    e.g. ``obs_goal_offset``), the networks are widened so that they start out ignoring the new
    ones."""
    from l2m_jax import env as env_lib
    from l2m_jax.task import OBS_KEYS, config_layout
    from l2m_jax.train import checkpoint as ckpt_lib
    from l2m_jax.train import ppo

    init_networks_match(run, ppo_cfg)
    saved_env = (saved_config(run) or {}).get("env", {})
    run_cfg = env_cfg.copy_and_resolve_references()
    for key in OBS_KEYS:
        run_cfg[key] = saved_env.get(key, ABSENT_MEANS.get(key, run_cfg[key]))
    env = env_lib.TouchEnv(run_cfg, worlds=ppo_cfg.num_envs)
    like = ppo.Trainer(env, ppo_cfg).init_state(0)
    mngr = ckpt_lib.manager(Path(run) / "checkpoints")
    restored = ckpt_lib.restore(mngr, like)
    if restored is None:
        raise SystemExit(f"--init {run}: no checkpoint found in {Path(run) / 'checkpoints'}")
    ts, meta = restored
    params = (ts.normalizer, ts.params.policy, ts.params.value)
    here = config_layout(env.index.nu, env_cfg)
    if here != env._layout:
        params = widen_observation(params, env._layout, here, run)
    return params, meta.get("env_steps")


def widen_observation(params, there: dict, here: dict, run="the --init run"):
    """Networks and normaliser of a run that observed layout ``there``, for layout ``here``,
    which must be ``there`` with entries appended: the new inputs get zero first-layer weights
    (the policy and value start out as they were) and a normaliser of mean 0, std 1."""
    import jax.numpy as jnp
    import numpy as np

    if list(here)[:len(there)] != list(there) or any(here[k] != there[k] for k in there):
        raise SystemExit(f"--init {run}: it observed {list(there)}, this leg {list(here)}; "
                         f"only entries appended at the end can be added to a trained network")
    n_old, n_new = sum(there.values()), sum(here.values())
    normalizer, policy, value = params

    def first_layer_widened(net):
        net = {"params": dict(net["params"])}
        first = min(net["params"], key=lambda k: int(k.split("_")[-1]))
        layer = dict(net["params"][first])
        k = layer["kernel"]
        assert k.shape[0] == n_old, (k.shape, n_old)
        layer["kernel"] = jnp.concatenate([k, jnp.zeros((n_new - n_old, k.shape[1]), k.dtype)])
        net["params"][first] = layer
        return net

    pad = n_new - n_old
    sv, std = np.asarray(normalizer.summed_variance), np.asarray(normalizer.std)
    count = float(np.median(sv / np.maximum(std, 1e-6) ** 2))   # Welford: std^2 = sv / count
    normalizer = normalizer.replace(
        mean=jnp.concatenate([normalizer.mean, jnp.zeros(pad, normalizer.mean.dtype)]),
        std=jnp.concatenate([normalizer.std, jnp.ones(pad, normalizer.std.dtype)]),
        summed_variance=jnp.concatenate([normalizer.summed_variance,
                                         jnp.full(pad, count, normalizer.summed_variance.dtype)]))
    return normalizer, first_layer_widened(policy), first_layer_widened(value)
