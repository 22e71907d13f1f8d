"""Writing a synthesis: tables, trajectories, summary, figures, and the printed table."""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import pandas as pd

from l2m_jax.analysis import stats
from l2m_jax.measures import PAST_RANGE_DEG

TRAJECTORY_RATE_HZ = 100.0


def _events_frame(results) -> pd.DataFrame:
    rows = [row for r in results for row in r["rows"]]
    df = pd.DataFrame(rows)
    first = ["episode", "run", "event", "step", "event_kind", "operator", "style", "hit",
             "emulator_hit", "emulator_changed", "emulator_element",
             "success", "errors", "movement_time_s", "contact_time_s", "contact_x_mm",
             "contact_y_mm", "contact_x_px", "contact_y_px", "target_x_mm", "target_y_mm",
             "width_mm", "target_source", "contact_error_mm", "path_length_mm", "peak_speed_mps",
             "effort_total", "effort_peak", "range_excess_deg", "range_excess_joint",
             "duration_s", "start_s", "end_reason", "steps"]
    return df[[c for c in first if c in df] + [c for c in df if c not in first]]


def _runs_frame(events: pd.DataFrame, results, dt) -> pd.DataFrame:
    g = events.groupby(["episode", "run"], sort=True)
    runs = pd.DataFrame({
        "events": g.size(),
        "misses": g["hit"].apply(lambda h: int((~h.astype(bool)).sum())),
        "wrong_touches": g["errors"].sum(),
        "all_hit": g["hit"].all(),
        "failures": g["success"].apply(lambda s: int((~s.astype(bool)).sum())),
        "effort_total": g["effort_total"].sum(),
        "effort_peak": g["effort_peak"].max(),
        "path_length_mm": g["path_length_mm"].sum(),
    }).reset_index()
    dur = {(r["rows"][0]["episode"], r["run"]): len(r["tip"]) * dt for r in results}
    runs["duration_s"] = [dur[(e, r)] for e, r in zip(runs["episode"], runs["run"])]
    runs["error_rate"] = runs["misses"] / runs["events"]
    return runs


def write_all(out: Path, log: Path, episodes, plans, results, used, opts, elapsed, workers) -> dict:
    from l2m_jax import plots
    import l2m_jax
    import mujoco

    dt = 1.0 / TRAJECTORY_RATE_HZ
    events = _events_frame(results)
    runs = _runs_frame(events, results, dt)
    events.to_parquet(out / "events.parquet", index=False)
    runs.to_parquet(out / "runs.parquet", index=False)
    _write_trajectories(out / "trajectories.npz", results, opts)

    per_event = []
    for (ep, k), g in events.groupby(["episode", "event"], sort=True):
        misses = int((~g["hit"].astype(bool)).sum())
        ci = stats.binomial_ci(misses, len(g))
        mt = g["movement_time_s"].dropna()
        per_event.append({
            "episode": ep, "event": int(k), "step": int(g["step"].iloc[0]),
            "kind": g["event_kind"].iloc[0], "operator": g["operator"].iloc[0],
            "style": g["style"].iloc[0],
            "target_mm": [float(g["target_x_mm"].iloc[0]), float(g["target_y_mm"].iloc[0])],
            "width_mm": float(g["width_mm"].iloc[0]), "target_source": g["target_source"].iloc[0],
            "runs": int(len(g)), "error_probability": misses / len(g),
            "error_probability_ci95": [ci.lo, ci.hi],
            "movement_time_s": stats.summarise(mt.to_numpy()) if len(mt) else None,
            "effort_total": stats.summarise(g["effort_total"].to_numpy()),
            "wrong_touches_mean": float(g["errors"].mean()),
            **_range_excess(g),
        })
    per_episode = []
    for (ep, p), (plan, posture) in zip([(e.episode_id, e) for e in episodes], plans):
        r = runs[runs["episode"] == ep]
        per_episode.append({
            "episode": ep, "source": str(p.source), "posture": posture,
            "operators": len(plan.operators), "unsupported": plan.unsupported,
            "notes": plan.notes, "runs": int(len(r)),
            "duration_s": stats.summarise(r["duration_s"].to_numpy()),
            "error_count": stats.summarise(r["misses"].to_numpy()),
            "error_rate": stats.summarise(r["error_rate"].to_numpy()),
            "effort_total": stats.summarise(r["effort_total"].to_numpy()),
            "all_events_hit": float(r["all_hit"].mean()),
            "runs_past_range": _runs_past_range(events[events["episode"] == ep]),
        })
    summary = {
        "log": str(Path(log).resolve()), "runs": opts.runs, "seed": opts.seed, "style": opts.style or "normal",
        "rest_movement": opts.rest, "trajectory_rate_hz": TRAJECTORY_RATE_HZ,
        "solver": opts.solver,
        "emulator": ({"kind": opts.emulator, "on_miss": opts.on_miss} if opts.emulator else None),
        "joint_trajectories_for_runs": min(opts.keep_joint_runs, opts.runs),
        "checkpoints": {f"{k[0]}{'_' + k[1] if k[1] else ''}_{k[2]}": {
            "path": str(path), "record": pol.meta.get("record", {}),
            "hand": pol.env_config["scene"]["hand"]} for k, (path, pol) in used.items()},
        "episodes": per_episode, "events": per_event,
        "wall_time_s": round(elapsed, 2), "workers": workers,
        "versions": {"l2m_jax": l2m_jax.__version__, "mujoco": mujoco.__version__,
                     "python": platform.python_version()},
        "files": ["events.parquet", "runs.parquet", "trajectories.npz", "summary.json"],
    }
    summary["files"] += plots.write_all(out, events, runs, results, plans)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    return summary


def _range_excess(g: pd.DataFrame) -> dict:
    """One event's range excess over its runs (docs/synthesis.md): its distribution (deg), the
    share of runs past :data:`~l2m_jax.measures.PAST_RANGE_DEG`, and the joints that went past."""
    x = g["range_excess_deg"].to_numpy(float)
    past = x > PAST_RANGE_DEG
    joints = g["range_excess_joint"][past].value_counts()
    return {"range_excess_deg": stats.summarise(x), "past_range": float(past.mean()),
            "past_range_joints": {str(j): int(n) for j, n in joints.items()}}


def _runs_past_range(events: pd.DataFrame) -> float:
    """Share of runs in which some movement took a joint past its range by more than
    :data:`~l2m_jax.measures.PAST_RANGE_DEG`."""
    past = events.assign(past=events["range_excess_deg"] > PAST_RANGE_DEG)
    return float(past.groupby("run")["past"].any().mean())


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _write_trajectories(path: Path, results, opts) -> None:
    """Ragged per-run arrays, concatenated with offsets (``run_offsets[i]:run_offsets[i+1]``)."""
    tips = [r["tip"] for r in results]
    offsets = np.cumsum([0] + [len(t) for t in tips])
    arrays = {
        "rate_hz": np.float64(TRAJECTORY_RATE_HZ),
        "fingertip_world_m": np.concatenate(tips).astype(np.float32),
        "run_offsets": offsets, "run_episode": np.array([r["rows"][0]["episode"] for r in results]),
        "run_episode_index": np.array([r["episode_index"] for r in results]),
        "contact_point_mm": np.concatenate([r["contact"] for r in results]).astype(np.float32),
        "run_index": np.array([r["run"] for r in results]),
        "event_bounds": np.array([b for r in results for b in r["bounds"]], np.int64),
        "event_run": np.array([i for i, r in enumerate(results) for _ in r["bounds"]]),
    }
    joint = [r for r in results if r["qpos"] is not None]
    if joint:
        jo = np.cumsum([0] + [len(r["qpos"]) for r in joint])
        arrays.update({
            "joint_runs": np.array([i for i, r in enumerate(results) if r["qpos"] is not None]),
            "joint_offsets": jo,
            "qpos": np.concatenate([r["qpos"] for r in joint]).astype(np.float32),
            "activation": np.concatenate([r["act"] for r in joint]).astype(np.float32),
        })
    np.savez_compressed(path, **arrays)


ID_WIDTH = 24   # widest episode id the printed table shows whole


def summary_table(summary: dict) -> str:
    w = summary["workers"]
    lines = [f"synthesised {summary['runs']} runs of {len(summary['episodes'])} episode(s) "
             f"from {summary['log']} in {summary['wall_time_s']:.1f} s "
             f"({f'{w} worker(s)' if isinstance(w, int) else w})", ""]
    for ep in summary["episodes"]:
        d, e, f = ep["duration_s"], ep["error_rate"], ep["effort_total"]
        lines.append(f"episode {ep['episode']} ({ep['operators']} operators, posture "
                     f"{ep['posture']}): duration {d['median']:.2f} s (IQR {d['q25']:.2f}-"
                     f"{d['q75']:.2f}), error rate mean {e['mean']:.3f}, effort total median "
                     f"{f['median']:.3f} %, all events hit in {100 * ep['all_events_hit']:.1f} % "
                     f"of runs")
        for u in ep["unsupported"]:
            lines.append(f"  not synthesised: step {u.get('step')} {u.get('action_type')} "
                         f"({u.get('reason', '')})")
    lines.append("")
    ids = [str(ev["episode"]) for ev in summary["events"]]
    wid = min(max([len("episode"), *map(len, ids)]), ID_WIDTH)
    lines.append(f"{'episode':>{wid}} {'ev':>3} {'kind':>6} {'target mm':>15} {'w mm':>5} "
                 f"{'P(error)':>9} {'95% CI':>13} {'MT s':>6} {'CE %':>7} {'past':>5}")
    for eid, ev in zip(ids, summary["events"]):
        mt = ev["movement_time_s"]["median"] if ev["movement_time_s"] else float("nan")
        lo, hi = ev["error_probability_ci95"]
        if len(eid) > wid:                   # keep the end: ids often share a long prefix
            eid = "..." + eid[len(eid) - wid + 3:]
        lines.append(f"{eid:>{wid}} {ev['event']:>3} {ev['kind']:>6} "
                     f"({ev['target_mm'][0]:6.1f},{ev['target_mm'][1]:6.1f}) {ev['width_mm']:5.1f} "
                     f"{ev['error_probability']:9.3f} [{lo:.3f},{hi:.3f}] {mt:6.3f} "
                     f"{ev['effort_total']['median']:7.3f} {ev['past_range']:5.2f}")
    lines.append("(P(error): share of runs whose first touch-down missed, Wilson 95 % CI; MT s: "
                 "median movement time; CE %: median total Consumed Endurance; past: share of "
                 f"runs that took a joint more than {PAST_RANGE_DEG:g} deg past its range)")
    past = [ev for ev in summary["events"] if ev["past_range"] > 0]
    if past:
        joints = sorted({j for ev in past for j in ev["past_range_joints"]})
        lines.append(f"warning: in {len(past)} of {len(summary['events'])} events some runs took "
                     f"a joint ({', '.join(joints)}) more than {PAST_RANGE_DEG:g} deg past its "
                     f"range, a movement no person makes (solver '{summary['solver']}'; "
                     "docs/results.md item 10)")
    return "\n".join(lines)
