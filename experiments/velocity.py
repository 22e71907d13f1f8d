"""Movement dynamics: fingertip speed profiles of taps on a 10 mm button (mean and 2.5-97.5 %
band over runs, time-normalised from lift-off to contact), tap phases (lift-off, pointing,
touch-down), the similarity to the minimum-jerk profile of the same amplitude and duration (of
the 3-D speed, and of the speed along the screen's plane, which leaves out the rise and fall), and
the path's geometry: its length against the on-screen distance, how high the fingertip rises
above the screen, and its speed when it strikes the screen.

    python -m experiments.velocity [--styles accurate normal fast] [--runs 200]
"""

import numpy as np

from experiments import _common as C
from l2m_jax import touch
from l2m_jax.analysis import velocity as V

START_MM, TARGET_MM = C.START_MM, C.TARGET_MM


def main(argv=None) -> int:
    p = C.parser("velocity", __doc__.split("\n\n")[0])
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    out, bands = {}, {}
    for style, runner in runners.items():
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        profiles, sims, planar, phases, paths = [], [], [], [], []
        dt = runner.config.ctrl_dt
        for _ in range(args.runs):
            res = C.tap_from(runner, rng, START_MM, TARGET_MM, 10.0)
            if res is None or res["liftoff_step"] is None or res["contact_step"] is None:
                continue
            a, b = res["liftoff_step"], res["contact_step"] + 1
            seg = res["traj"].tip[a:b]
            if len(seg) < 4:
                continue
            sp = V.speed(seg, dt)
            profiles.append(V.time_normalise(sp))
            sims.append(V.similarity_to_minimum_jerk(sp, dt))
            local = touch.to_phone(seg, runner.screen)
            h = local[:, 2]
            planar.append(V.similarity_to_minimum_jerk(V.speed(local[:, :2], dt), dt))
            ph = V.phases(sp, h, dt)
            phases.append(ph)
            paths.append((1000 * V.path_length(seg), 1000 * np.max(h), sp[-1]))
        if not profiles:
            out[style] = {"n": 0}
            continue
        mean, lo, hi = V.mean_band(np.asarray(profiles))
        bands[style] = (mean, lo, hi)
        out[style] = {
            "n": len(profiles),
            "min_jerk_corr_median": float(np.median([s.corr for s in sims])),
            "min_jerk_nrmse_median": float(np.median([s.nrmse for s in sims])),
            "peak_time_fraction_median": float(np.median([s.peak_time_fraction for s in sims])),
            "planar_min_jerk_corr_median": float(np.median([s.corr for s in planar])),
            "planar_peak_time_fraction_median": float(np.median([s.peak_time_fraction
                                                                 for s in planar])),
            "peak_speed_mps_median": float(np.median([np.max(p) for p in profiles])),
            "phases_s_median": {k: float(np.nanmedian([x.durations[k] for x in phases]))
                                for k in ("lift_off", "pointing", "touch_down")},
            "screen_distance_mm": float(np.hypot(*np.subtract(TARGET_MM, START_MM))),
            "path_length_mm_median": float(np.median([x[0] for x in paths])),
            "max_height_mm_median": float(np.median([x[1] for x in paths])),
            "touchdown_speed_mps_median": float(np.median([x[2] for x in paths])),
        }
    plt = C.plt()
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for style, (mean, lo, hi) in bands.items():
        x = np.linspace(0, 1, len(mean))
        ax.plot(x, mean, label=style)
        ax.fill_between(x, lo, hi, alpha=0.2)
    ax.set_xlabel("normalised time (lift-off to contact)")
    ax.set_ylabel("fingertip speed (m/s)")
    ax.legend()
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "velocity.png", dpi=120)
    path = C.write(args.out, "velocity", {"styles": out, "missing_styles": missing,
                                          "runs": args.runs, **C.provenance(runners)})
    for style, d in out.items():
        if d["n"]:
            print(f"{style}: {d['n']} taps, min-jerk corr {d['min_jerk_corr_median']:.2f}, peak "
                  f"{d['peak_speed_mps_median']:.2f} m/s at {d['peak_time_fraction_median']:.2f} "
                  f"of the movement (along the screen: corr "
                  f"{d['planar_min_jerk_corr_median']:.2f}, peak at "
                  f"{d['planar_peak_time_fraction_median']:.2f}); path "
                  f"{d['path_length_mm_median']:.0f} mm for "
                  f"{d['screen_distance_mm']:.0f} mm on the screen, up to "
                  f"{d['max_height_mm_median']:.0f} mm above it, touch-down at "
                  f"{d['touchdown_speed_mps_median']:.2f} m/s (medians)")
    print(f"wrote {path} and velocity.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
