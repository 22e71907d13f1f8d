"""Aim or noise: where a tap's first touch-down error comes from. For random pairs of a start
button and a target anywhere on the screen, each pair is tapped once with the motor noise off
(the policy's aim: the offset of its first touch-down from the target) and ``--repeats`` times
with it on; per style and button size it reports the error rate without noise, with noise, and
with the noise alone (each noisy touch-down measured from the same pair's noise-free one, as if
the policy aimed exactly), with Wilson 95 % intervals; and, for the noise-free misses that
still succeed, how they were corrected (steps to the successful touch-down, the touch-downs on
the way, how high the fingertip lifted, how far it slid on the glass).

    python -m experiments.aim [--styles accurate normal fast] [--pairs 100] [--repeats 10]
        [--sizes 4 10]
"""

import numpy as np
from scipy import stats as stats_

from experiments import _common as C
from l2m_jax import touch
from l2m_jax.analysis import stats
from l2m_jax.evaluate import button_room

MIN_DISTANCE_MM = 20.0


def random_pairs(rng, n: int, phone, width_mm: float = 10.0, start_width_mm: float = 14.0):
    """``n`` (start, target) centre pairs (mm): the start a ``start_width_mm`` button, the target
    one of ``width_mm`` (so the same pairs serve every smaller size), both anywhere on the screen
    on the sensor grid, at least MIN_DISTANCE_MM apart."""
    pairs = []
    while len(pairs) < n:
        s = rng.uniform(-1, 1, 2) * button_room(phone, start_width_mm)
        t = rng.uniform(-1, 1, 2) * button_room(phone, width_mm)
        s, t = (np.trunc(p / phone.grid_mm) * phone.grid_mm for p in (s, t))   # inwards
        if np.hypot(*(t - s)) >= MIN_DISTANCE_MM:
            pairs.append((tuple(float(v) for v in s), tuple(float(v) for v in t)))
    return pairs


def _rate(k: int, n: int) -> dict:
    ci = stats.binomial_ci(k, n) if n else None
    return {"errors": k, "n": n, "error_rate": k / n if n else None,
            "ci95": [ci.lo, ci.hi] if ci else None}


def movement_frame(rows) -> np.ndarray:
    """Noise-free offsets in the frame of each movement: (across, along) in mm, along > 0 past
    the target, across > 0 to the right of the direction of movement."""
    out = []
    for r in rows:
        u = np.subtract(r["target_mm"], r["start_mm"])
        u = u / np.linalg.norm(u)
        o = np.asarray(r["aim_offset_mm"])
        out.append((o[0] * u[1] - o[1] * u[0], o @ u))
    return np.asarray(out).reshape(-1, 2)


def wrong_contact_bouts(contact_state) -> list[int]:
    """Lengths (control steps) of the stretches in contact off the target."""
    out, n = [], 0
    for c in np.asarray(contact_state):
        if c == touch.ELSEWHERE:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out + ([n] if n else [])


def correction(traj, first_down: int, tip_radius_m: float) -> dict | None:
    """How a tap that missed on its first touch-down (control step ``first_down``) still
    succeeded: control steps from that touch-down to the successful one (the run's last: the
    runner stops at success), the touch-downs from the first to it, the highest the fingertip
    rose above the screen in between (mm; the sensor counts contact within 0.5 mm, so a lift of
    a few mm is a tap, not a bounce along the glass), and the distance the contact point slid
    while in contact. None when no later touch-down succeeded."""
    downs = np.flatnonzero(traj.touch_down)
    downs = downs[downs >= first_down]
    if len(downs) < 2:
        return None
    seg = slice(first_down, int(downs[-1]) + 1)
    height = (traj.tip_phone[seg, 2] - tip_radius_m) * 1000.0
    pts = traj.point_mm[seg]
    step = np.hypot(*np.diff(pts, axis=0).T)                 # NaN across steps out of contact
    return {"steps": int(downs[-1]) - first_down, "touchdowns": int(len(downs)),
            "max_lift_mm": float(height.max()), "slide_mm": float(np.nansum(step))}


def _strike_speed(res: dict, dt: float) -> float:
    """Speed (m/s) along the screen's plane over the control step that ended in touch-down."""
    k = res["contact_step"]
    tip = res["traj"].tip_phone
    return float(np.hypot(*(tip[k, :2] - tip[k - 1, :2])) / dt) if k >= 1 else None


def _median(rows: list[dict], key: str) -> float | None:
    return float(np.median([r[key] for r in rows])) if rows else None


def _pct(rate: dict) -> str:
    return "n/a" if rate["error_rate"] is None else f"{100 * rate['error_rate']:.0f} %"


def _speed(v) -> str:
    return "n/a" if v is None else f"{v:.2f} m/s"


def _mm(v) -> str:
    return "n/a" if v is None else f"{v:.1f} mm"


def aim_study(runner, pairs, width_mm: float, repeats: int, rng) -> dict:
    """One style, one button size: noise-free and noisy first touch-downs for every pair. A pair
    whose noise-free start tap fails or whose noise-free tap never touches down has no aim: it
    is counted (``no_aim``) and its noisy taps count for the noisy rate only."""
    rows = []
    free_miss = noisy_miss = noisy_n = alone_miss = alone_n = 0
    for start, target in pairs:
        free = C.tap_from(runner, None, start, target, width_mm, noise_on=False)
        has_aim = free is not None and bool(np.isfinite(free["contact_mm"][0]))
        p0 = np.asarray(free["contact_mm"]) if has_aim else None
        free_miss += has_aim and not free["hit"]
        pts = []
        for _ in range(repeats):
            res = C.tap_from(runner, rng, start, target, width_mm)
            if res is None or not np.isfinite(res["contact_mm"][0]):
                continue          # the start tap failed, or no touch-down: counted in noisy_n
            p = np.asarray(res["contact_mm"])
            pts.append(p)
            noisy_n += 1
            noisy_miss += not res["hit"]
            if has_aim:
                alone_n += 1
                alone_miss += bool(np.hypot(*(p - p0)) > width_mm / 2)
        pts = np.asarray(pts).reshape(-1, 2)
        strike = _strike_speed(free, runner.config.ctrl_dt) if has_aim else None
        bouts = wrong_contact_bouts(free["traj"].contact_state) if free else []
        fix = (correction(free["traj"], free["contact_step"], runner.scene_config.fingertip_radius)
               if has_aim and not free["hit"] and free["success"] else None)
        rows.append({"start_mm": start, "target_mm": target,
                     "aim": ("ok" if has_aim else
                             "start tap failed" if free is None else "no touch-down"),
                     "aim_offset_mm": (p0 - target).tolist() if has_aim else None,
                     "aim_hit": bool(free["hit"]) if has_aim else None,
                     "strike_planar_speed_m_s": strike,
                     "noise_free_wrong_contact_steps": bouts,
                     "noise_free_success": bool(free["success"]) if free else None,
                     "noise_free_errors": int(free["errors"]) if free else None,
                     "noise_free_correction": fix,
                     "noisy_touchdowns": len(pts),
                     "noisy_mean_offset_mm": (pts.mean(0) - target).tolist() if len(pts) else None,
                     "noisy_sd_mm": pts.std(0).tolist() if len(pts) > 1 else None})
    aimed = [r for r in rows if r["aim"] == "ok"]
    aim = np.array([r["aim_offset_mm"] for r in aimed]).reshape(-1, 2)
    track = movement_frame(aimed)
    sds = np.array([r["noisy_sd_mm"] for r in rows if r["noisy_sd_mm"] is not None]).reshape(-1, 2)
    missed = [r for r in aimed if not r["aim_hit"]]
    all_bouts = [b for r in rows for b in r["noise_free_wrong_contact_steps"]]
    fixes = [r["noise_free_correction"] for r in missed if r["noise_free_correction"]]
    speeds = [r["strike_planar_speed_m_s"] for r in aimed
              if r["strike_planar_speed_m_s"] is not None]
    both = [(r["strike_planar_speed_m_s"], float(np.hypot(*r["noisy_sd_mm"]))) for r in aimed
            if r["noisy_sd_mm"] is not None and r["strike_planar_speed_m_s"] is not None]
    rho = (float(stats_.spearmanr(*np.array(both).T).statistic) if len(both) > 2 else None)
    return {"width_mm": width_mm, "pairs": len(pairs), "repeats": repeats,
            "no_aim": len(rows) - len(aimed),
            "noise_free": _rate(free_miss, len(aimed)),
            "noisy": _rate(noisy_miss, noisy_n),
            "noisy_taps_without_touchdown": len(pairs) * repeats - noisy_n,
            "noise_alone": _rate(alone_miss, alone_n),
            "aim_offset_mm_median": float(np.median(np.hypot(*aim.T))) if len(aim) else None,
            "aim_offset_mm_mean_xy": aim.mean(0).tolist() if len(aim) else None,
            "aim_along_mm_median": float(np.median(track[:, 1])) if len(aim) else None,
            "aim_along_mm_mean": float(track[:, 1].mean()) if len(aim) else None,
            "aim_across_mm_median": float(np.median(track[:, 0])) if len(aim) else None,
            "noise_sd_mm_median_xy": np.median(sds, axis=0).tolist() if len(sds) else None,
            "noise_free_misses_still_succeeding": sum(r["noise_free_success"] for r in missed),
            "noise_free_misses": len(missed),
            "correction_steps_median": _median(fixes, "steps"),
            "correction_touchdowns_median": _median(fixes, "touchdowns"),
            "correction_max_lift_mm_median": _median(fixes, "max_lift_mm"),
            "correction_slide_mm_median": _median(fixes, "slide_mm"),
            "corrections": len(fixes),
            "corrections_lifting_under_2mm": sum(f["max_lift_mm"] < 2.0 for f in fixes),
            "strike_planar_speed_m_s_median": float(np.median(speeds)) if speeds else None,
            "spearman_scatter_vs_strike_speed": rho,
            "noise_free_wrong_contacts": len(all_bouts),
            "wrong_contact_steps_median": float(np.median(all_bouts)) if all_bouts else None,
            "runs": rows}


def main(argv=None) -> int:
    p = C.parser("aim", __doc__.split("\n\n")[0], runs=None)
    p.add_argument("--pairs", type=int, default=100, help="random start/target pairs (100)")
    p.add_argument("--repeats", type=int, default=10, help="noisy taps per pair (10)")
    p.add_argument("--sizes", type=float, nargs="+", default=[4.0, 10.0])
    args = p.parse_args(argv)
    if args.pairs < 1 or args.repeats < 1:
        p.error("--pairs and --repeats must be at least 1")
    runners, missing = C.runners(args)
    out, lines = {}, []
    for style, runner in runners.items():
        phone = runner.scene_config.phone
        pairs = random_pairs(np.random.default_rng(args.seed), args.pairs, phone,
                             max(max(args.sizes), 10.0))
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        out[style] = []
        for w in args.sizes:
            d = aim_study(runner, pairs, w, args.repeats, rng)
            out[style].append(d)
            lines.append(
                f"{style} {w:g} mm: error without noise {_pct(d['noise_free'])}"
                f", with noise {_pct(d['noisy'])}, noise alone {_pct(d['noise_alone'])}; "
                f"aim off by {_mm(d['aim_offset_mm_median'])} (median; along the movement "
                f"{_mm(d['aim_along_mm_median'])}; {d['no_aim']} pairs "
                f"without a noise-free touch-down), noise SD "
                + ("n/a" if d["noise_sd_mm_median_xy"] is None else
                   "{:.1f} x {:.1f} mm".format(*d["noise_sd_mm_median_xy"]))
                + f"; strikes at {_speed(d['strike_planar_speed_m_s_median'])} along the screen"
                + ("" if d["spearman_scatter_vs_strike_speed"] is None else
                   f" (scatter vs strike speed: Spearman "
                   f"{d['spearman_scatter_vs_strike_speed']:.2f})")
                + ("" if d["correction_steps_median"] is None else
                   f"; misses corrected in {d['correction_steps_median']:.0f} steps by lifting "
                   f"{d['correction_max_lift_mm_median']:.1f} mm (medians; "
                   f"{d['corrections_lifting_under_2mm']} of "
                   f"{d['corrections']} under 2 mm)"))
            print(lines[-1], flush=True)
    plt = C.plt()
    styles = list(out)
    fig, axes = plt.subplots(1, max(len(styles), 1), figsize=(3.2 * max(len(styles), 1), 3.4),
                             squeeze=False)
    for ax, style in zip(axes[0], styles):
        for d, marker in zip(out[style], "ox+^"):
            off = movement_frame([r for r in d["runs"] if r["aim"] == "ok"])
            ax.scatter(off[:, 0], off[:, 1], s=10, marker=marker, alpha=0.6,
                       label=f"{d['width_mm']:g} mm")
            ax.add_patch(plt.Circle((0, 0), d["width_mm"] / 2, fill=False, lw=0.8, ec="grey"))
        ax.set_aspect("equal")
        ax.axhline(0, lw=0.5, c="grey")
        ax.set_xlim(-12, 12)
        ax.set_ylim(-16, 8)
        ax.set_title(f"{style}: noise-free first touch-down", fontsize=9)
        ax.set_xlabel("across the movement (mm)")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("along the movement (mm; < 0 short)")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "aim.png", dpi=120)
    path = C.write(args.out, "aim", {"studies": out, "missing_styles": missing,
                                     "pairs": args.pairs, "repeats": args.repeats,
                                     "min_distance_mm": MIN_DISTANCE_MM, "seed": args.seed,
                                     "posture": args.posture, "summary": lines,
                                     **C.provenance(runners)})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
