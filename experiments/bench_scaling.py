"""Scaling over local devices: environment steps/s of the sharded, vmapped step and synthesised
episode repetitions/s of the batched synthesis (l2m_jax/batched.py), for 1, 2, 4 ... devices.

    python -m experiments.bench_scaling [--per-device 1024] [--steps 20] [--out FILE]

Weak scaling: the batch grows with the device count (``--per-device`` worlds each). On a CPU,
``XLA_FLAGS=--xla_force_host_platform_device_count=4`` gives four CPU devices to exercise the code
path (the figures then say nothing about GPUs). JSON to docs/benchmarks/ by default.
"""

import argparse
import json
import time
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--per-device", type=int, default=1024)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--hand", default="locked", choices=("full", "locked"))
    p.add_argument("--synth-runs-per-device", type=int, default=64)
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/tap_normal.npz"))
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    from l2m_jax import jax_setup
    jax_setup.enable_compilation_cache()
    import jax
    from l2m_jax import env as env_lib, parallel, policy
    from l2m_jax.batched import BatchedRunner
    from l2m_jax.runner import Task
    from experiments.bench_env import time_two_calls

    n_all = jax.local_device_count()
    counts = [n for n in (1, 2, 4, 8, 16) if n <= n_all]
    cfg = env_lib.default_config()
    cfg.scene.hand = args.hand
    env = env_lib.TouchEnv(cfg)
    rows = []
    for n in counts:
        batch = args.per_device * n
        mesh = parallel.data_mesh(n)
        P = jax.sharding.PartitionSpec
        keys = parallel.split_batch(jax.random.split(jax.random.PRNGKey(0), batch), mesh)
        state = jax.jit(parallel.per_device(jax.vmap(env.reset), mesh, P("data"), P("data")))(keys)
        vstep = jax.vmap(env.step)

        def local(s, key):          # one device's worlds
            k0 = jax.random.fold_in(key, jax.lax.axis_index("data") if mesh is not None else 0)

            def body(c, k):
                a = 0.3 * jax.random.uniform(k, c.obs.shape[:1] + (env.action_size,),
                                             minval=-1, maxval=1)
                return vstep(c, a), None
            return jax.lax.scan(body, s, jax.random.split(k0, args.steps))[0]

        run = jax.jit(parallel.per_device(local, mesh, in_specs=(P("data"), P()),
                                          out_specs=P("data")))

        compile_s, run_s = time_two_calls(run, state)
        env_sps = batch * args.steps / run_s
        row = {"devices": n, "batch": batch, "env_steps_per_s": round(env_sps, 1),
               "physics_steps_per_s": round(env_sps * env.n_substeps, 1),
               "compile_s": round(compile_s, 1)}
        if args.checkpoint.exists():
            br = BatchedRunner({"tap": policy.load(args.checkpoint)}, devices=n)
            runs = args.synth_runs_per_device * n
            s = br.rest_states(jax.random.split(jax.random.PRNGKey(3), runs))
            task = Task("tap", (0.0, -15.0), 10.0)
            br.run(task, s)                      # compile
            s = br.rest_states(jax.random.split(jax.random.PRNGKey(4), runs))
            t = time.perf_counter()
            br.run(task, s)
            row["synth_taps_per_s"] = round(runs / (time.perf_counter() - t), 2)
            row["synth_runs"] = runs
        rows.append(row)
        print(row, flush=True)
    dev = jax.devices()[0].device_kind
    doc = {"device": dev, "backend": jax.default_backend(), "local_devices": n_all,
           "hand": args.hand, "per_device": args.per_device, "steps": args.steps, "rows": rows,
           "note": "weak scaling: batch = per_device x devices"}
    out = args.out or Path("docs/benchmarks") / f"scaling_{dev.replace(' ', '_')}_x{n_all}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
