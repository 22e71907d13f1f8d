"""Figures of a synthesis (PNG): fingertip paths over the phone, contact heat map, speed
profiles, distributions of the measures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from l2m_jax.scene import Phone

MAX_PATHS = 20


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _screen_outline(ax, phone: Phone):
    hw, hh = phone.screen_w_mm / 2, phone.screen_h_mm / 2
    ax.plot([-hw, hw, hw, -hw, -hw], [-hh, -hh, hh, hh, -hh], color="k", lw=1)


def _targets(ax, events, plans):
    import matplotlib.patches as mp
    for p, _ in plans:
        for k, op in enumerate(p.operators):
            if op.box_mm is not None:
                x0, y0, x1, y1 = op.box_mm
                ax.add_patch(mp.Rectangle((min(x0, x1), min(y0, y1)), abs(x1 - x0), abs(y1 - y0),
                                          fill=False, ec="tab:green", lw=1))
            ax.add_patch(mp.Circle(op.target_mm, op.width_mm / 2, fill=False, ec="tab:red", lw=1))
            ax.annotate(str(k), op.target_mm, color="tab:red", fontsize=7, ha="center", va="center")
            if op.kind == "swipe":
                ax.annotate("", op.end_mm, op.target_mm,
                            arrowprops=dict(arrowstyle="->", color="tab:red", lw=1))


def write_all(out: Path, events, runs, results, plans) -> list[str]:
    from l2m_jax import scene as scene_lib, touch
    plt = _plt()
    phone = plans[0][0].phone
    posture = plans[0][1]
    idx = scene_lib.scene_index(scene_lib.mjx_model(scene_lib.SceneConfig(posture=posture)))
    screen = touch.Screen.from_scene(idx, phone)
    files = []

    # 1. fingertip paths over the phone (phone frame)
    fig = plt.figure(figsize=(6, 7))
    ax = fig.add_subplot(projection="3d")
    hw, hh = phone.screen_w_mm / 2, phone.screen_h_mm / 2
    ax.plot([-hw, hw, hw, -hw, -hw], [-hh, -hh, hh, hh, -hh], [0] * 5, color="k")
    for r in results[:MAX_PATHS]:
        p = touch.to_phone(r["tip"], screen) * 1000
        ax.plot(p[:, 0], p[:, 1], p[:, 2] - 6.0, lw=0.6, alpha=0.7)
    for pl, _ in plans:
        for op in pl.operators:
            ax.scatter(*op.target_mm, 0, color="tab:red", s=12)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("fingertip height (mm)")
    ax.set_title(f"fingertip paths ({min(len(results), MAX_PATHS)} runs), phone frame")
    fig.tight_layout()
    fig.savefig(out / "paths_3d.png", dpi=120)
    plt.close(fig)
    files.append("paths_3d.png")

    # 2. heat map of first contacts
    fig, ax = plt.subplots(figsize=(4.2, 8))
    pts = events[["contact_x_mm", "contact_y_mm"]].dropna().to_numpy()
    if len(pts):
        h = ax.hist2d(pts[:, 0], pts[:, 1], bins=[int(hw * 2 / 1.25), int(hh * 2 / 1.25)],
                      range=[[-hw, hw], [-hh, hh]], cmap="magma_r", cmin=1)
        fig.colorbar(h[3], ax=ax, label="touch-downs per 1.25 mm cell")
    _screen_outline(ax, phone)
    _targets(ax, events, plans)
    ax.set_aspect("equal")
    ax.set_xlim(-hw - 3, hw + 3)
    ax.set_ylim(-hh - 3, hh + 3)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("first contact of each event (red: targets)")
    fig.tight_layout()
    fig.savefig(out / "contacts_heatmap.png", dpi=120)
    plt.close(fig)
    files.append("contacts_heatmap.png")

    # 3. speed profiles per event
    dt = 0.01
    n_ev = max(len(p.operators) for p, _ in plans)
    cols = min(n_ev, 3)
    rows_ = int(np.ceil(n_ev / cols))
    fig, axes = plt.subplots(rows_, cols, figsize=(4 * cols, 2.6 * rows_), squeeze=False)
    for k in range(n_ev):
        ax = axes[k // cols][k % cols]
        for r in results[:50]:
            if k >= len(r["bounds"]):
                continue
            a, b = r["bounds"][k]
            seg = r["tip"][a:b]
            if len(seg) > 2:
                v = np.linalg.norm(np.diff(seg, axis=0), axis=1) / dt
                ax.plot(np.arange(len(v)) * dt, v, color="tab:blue", alpha=0.15, lw=0.8)
        ax.set_title(f"event {k}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("speed (m/s)")
    for k in range(n_ev, rows_ * cols):
        axes[k // cols][k % cols].axis("off")
    fig.tight_layout()
    fig.savefig(out / "speed_profiles.png", dpi=110)
    plt.close(fig)
    files.append("speed_profiles.png")

    # 4. distributions
    fig, axes = plt.subplots(1, 4, figsize=(14, 3))
    for ax, (data, label) in zip(axes, [
            (runs["duration_s"], "episode duration (s)"), (runs["misses"], "errors per run"),
            (runs["effort_total"], "effort, CE total (%)"),
            (events["movement_time_s"].dropna(), "movement time per event (s)")]):
        ax.hist(np.asarray(data, float), bins=20, color="tab:gray")
        ax.set_xlabel(label)
    axes[0].set_ylabel("runs")
    fig.tight_layout()
    fig.savefig(out / "distributions.png", dpi=110)
    plt.close(fig)
    files.append("distributions.png")
    return files
