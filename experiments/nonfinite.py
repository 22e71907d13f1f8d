"""How often MJX worlds go non-finite under a trained policy, per physics precision and mass-matrix
form: the A/B test for the non-finite worlds that GPU training reports (docs/training.md).

    python -m experiments.nonfinite [--worlds 256] [--steps 300] [--level 6]
        [--precisions highest default] [--jacobian auto] [--actions sampled|deterministic]
        [--physics trained|current] [--checkpoint checkpoints/tap_normal.npz] [--out FILE]

GPU training ended 3 % (level 2) to 5-9 % (level 6) of its episodes with non-finite physics; the
CPU runner never did. Each configuration here runs ``--worlds`` environments for ``--steps``
control steps at curriculum level ``--level`` (episodes restart as in training), with the
policy's exploring (sampled) actions by default, and counts episodes, non-finite episodes and
successes, and when in its episode each non-finite world went bad. JAX's default float32 matmul
is TF32 on Ampere/Hopper GPUs (``--precisions default``); on a CPU both precisions are float32.
JSON to docs/benchmarks/nonfinite_<device>.json by default.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def count(env, params, action_size, worlds, steps, sampled, seed):
    """Episodes, non-finite episodes, successes and non-finite events of one configuration."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from l2m_jax import policy as policy_lib

    layers, mean, std = params

    @jax.jit
    def step(s, key):
        if sampled:
            a = policy_lib.sample_jax(layers, mean, std, s.obs, action_size, key)
        else:
            a = policy_lib.forward(layers, mean, std, s.obs, action_size, xp=jnp)
        new = jax.vmap(env.step)(s, a)
        i = new.info
        return new, (i["ep_done"], i["ep_nonfinite"], i["ep_success"], s.info["step"])

    key = jax.random.PRNGKey(seed)
    s = jax.jit(jax.vmap(env.reset))(jax.random.split(key, worlds))
    done = bad = ok = 0
    events = []
    t0 = time.time()
    for t in range(steps):
        key, k = jax.random.split(key)
        s, (d, nf, sc, at) = step(s, k)
        d, nf, sc, at = map(np.asarray, (d, nf, sc, at))
        done, bad, ok = done + int(d.sum()), bad + int(nf.sum()), ok + int(sc.sum())
        events += [{"control_step": t, "world": int(w), "episode_step": int(at[w])}
                   for w in np.nonzero(nf)[0]]
        if t == 0:
            t_compile = time.time() - t0
    return {"episodes": done, "nonfinite_episodes": bad, "successes": ok,
            "nonfinite_rate": bad / max(done, 1), "success_rate": ok / max(done, 1),
            "compile_s": round(t_compile, 1), "wall_s": round(time.time() - t0, 1),
            "events": events[:200]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/tap_normal.npz"))
    p.add_argument("--worlds", type=int, default=256)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--level", type=int, default=6, help="curriculum level of the tasks")
    p.add_argument("--precisions", nargs="+", default=["highest", "default"])
    p.add_argument("--jacobian", default="auto", choices=("auto", "dense", "sparse"))
    p.add_argument("--actions", default="sampled", choices=("sampled", "deterministic"))
    p.add_argument("--physics", default="current", choices=("trained", "current"),
                   help="the scene the policy file records (older files: the soft contacts), "
                        "or today's scene")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.worlds < 1 or args.steps < 1:
        p.error("--worlds and --steps must be at least 1")

    from l2m_jax import jax_setup
    jax_setup.enable_compilation_cache()
    import jax
    import jax.numpy as jnp
    from l2m_jax import config as config_lib, env as env_lib, policy as policy_lib
    from l2m_jax.runner import env_config_of

    pol = policy_lib.load(args.checkpoint)
    stored = dict(pol.env_config)
    if args.physics == "current":   # today's contact parameters, not the file's (or legacy) ones
        now = config_lib.default_config().scene
        stored["scene"] = {**stored.get("scene", {}),
                           **{k: now[k] for k in config_lib.LEGACY_SCENE}}
    params = (tuple((jnp.asarray(w), jnp.asarray(b)) for w, b in pol.layers),
              jnp.asarray(pol.obs_mean), jnp.asarray(pol.obs_std))
    device = jax.devices()[0].device_kind
    rows = []
    for precision in args.precisions:
        cfg = env_config_of(stored)
        if not 0 <= args.level < len(cfg.curriculum.levels):
            p.error(f"--level {args.level} outside the curriculum's 0..{len(cfg.curriculum.levels) - 1}")
        cfg.curriculum.start_level = args.level
        cfg.physics_precision = precision
        cfg.jacobian = args.jacobian
        env = env_lib.TouchEnv(cfg)
        r = count(env, params, pol.action_size, args.worlds, args.steps,
                  args.actions == "sampled", args.seed)
        r.update(precision=precision, jacobian=env_lib.mjx_jacobian(args.jacobian))
        rows.append(r)
        print(f"{device}: precision {precision:8s} {r['jacobian']:6s} mass matrix: "
              f"{r['nonfinite_episodes']} of {r['episodes']} episodes non-finite "
              f"({100 * r['nonfinite_rate']:.1f} %), success {100 * r['success_rate']:.1f} %, "
              f"{r['wall_s']} s", flush=True)
    out = args.out or Path("docs/benchmarks") / f"nonfinite_{device.replace(' ', '_')}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "device": device, "backend": jax.default_backend(), "checkpoint": str(args.checkpoint),
        "worlds": args.worlds, "steps": args.steps, "level": args.level,
        "actions": args.actions, "physics": args.physics, "rows": rows}, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
