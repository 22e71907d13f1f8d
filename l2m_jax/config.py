"""Configuration of the touch environment (shared by the MJX environment, the trainer and the
CPU runner; no JAX here). ``l2m_jax.env.default_config`` is this module's :func:`default_config`.
"""

from __future__ import annotations

from ml_collections import config_dict

from l2m_jax import noise, scene

OPERATORS = ("tap", "swipe")

# Curriculum levels: stage, tolerance_mm, grid_mm, width_min_mm, width_max_mm
# (see l2m_jax.curriculum).
DEFAULT_LEVELS = (
    (1, 25.0, 40.0, 13.0, 13.0),
    (1, 15.0, 20.0, 12.0, 13.0),
    (1, 8.0, 10.0, 10.0, 13.0),
    (2, 4.0, 5.0, 8.0, 14.0),
    (2, 2.0, 2.5, 6.0, 14.0),
    (3, 1.0, 1.25, 5.0, 14.0),
    (3, 0.0, 1.25, 4.0, 14.0),
)


def default_config() -> config_dict.ConfigDict:
    """Configuration of the touch environment. Override entries, then pass to :class:`TouchEnv`."""
    c = config_dict.ConfigDict()
    c.operator = "tap"                    # tap | swipe
    c.scene = config_dict.ConfigDict(dict(
        posture="flat",                   # flat | handheld
        hand="full",                      # full (38 joints, 63 muscles) | locked (hand rigid)
        solver="newton", iterations=4, ls_iterations=8, tolerance=1e-6,
        table_contact=True, fingertip_radius=0.006,
        contact_solref=(0.004, 1.0), contact_solimp=(0.95, 0.99, 0.001, 0.5, 2.0),
        screen_depth_mm=30.0,
        phone_pos=config_dict.placeholder(tuple), phone_tilt=config_dict.placeholder(float),
    ))
    c.impl = "jax"                        # physics: MJX jax | warp, or cpu (host CPU MuJoCo)
    c.host_threads = None                 # impl="cpu": threads stepping the worlds (None: all cores)
    # impl="warp" only: contact slots of all worlds together (MJX make_data's naconmax). None:
    # TouchEnv(worlds=N) sizes it, N x the scene's contacts per world (the trainer passes num_envs)
    c.naconmax = config_dict.placeholder(int)
    # MJX mass matrix: dense | sparse | auto (sparse on a CPU backend, where XLA's batched dense
    # Cholesky deadlocks at wide vmap batches (REFERENCE.md "Pitfalls"); dense on GPUs)
    c.jacobian = "auto"
    # matmul precision of the MJX physics: "highest" (true float32) or "default" (JAX's choice:
    # TF32 on Ampere/Hopper GPUs, 10-bit mantissas, which makes MJX training unstable:
    # mujoco_playground issue 86) or any other jax_default_matmul_precision value. The policy
    # and value networks keep JAX's default either way.
    c.physics_precision = "highest"
    c.sim_dt = 0.002                      # physics step (s)
    c.ctrl_dt = 0.01                      # control step (s): 5 physics steps
    c.episode_seconds = 2.5
    c.noise = config_dict.ConfigDict(dict(enabled=True, k_sdn=noise.K_SDN, k_cn=noise.K_CN))
    c.touch_threshold_mm = 0.5
    c.reward = config_dict.ConfigDict(dict(
        style="normal",                   # fast | normal | accurate (wrong-contact weight)
        w_error=config_dict.placeholder(float),  # overrides the style's weight when set
        w_distance=1.0, w_activation=10.0, w_jerk=1.0,
        terminal=1000.0,
        shaping_budget=900.0,             # bound on an episode's shaping; None: paper's weights unscaled
        end_on_wrong_touch=False,         # training variant: a tap's wrong touch-down ends it as a failure
        dist_scale=0.25, jerk_scale=500.0,
        # not in the paper: a cost on the posture's joints near their range's bounds (reward.py)
        w_joint_limit=0.0, limit_margin_deg=5.0,
        # not in the paper: an episode whose posture leans this much on its bounds (the joint-limit
        # term's mean nearness, 0-1; the rest pose 0.17) ends as a failure; None: never
        end_at_limit=None,
        # not in the paper: an episode in which a joint goes this far (deg) past its range (the
        # synthesis summary's range excess, any limited joint) ends as a failure, as end_at_limit's
        # do; None: never. One joint alone trips it, where end_at_limit takes a mean
        end_past_range_deg=None,
        # not in the paper: pay for the arm's closeness to the goal's in-range posture
        # (l2m_jax.guide; reward.py's posture_guide), w_posture_guide per step, the mean joint
        # distance over guide_scale_deg capped at 1; guide_postures: the table's .npz (None:
        # mjcf/guide_postures/{posture}_{hand}.npz); guide_sigma_mm: its blending width;
        # guide_chained_only: chained episodes only
        w_posture_guide=0.0, guide_scale_deg=30.0,
        guide_postures=config_dict.placeholder(str), guide_sigma_mm=10.0,
        guide_chained_only=True,
    ))
    c.curriculum = config_dict.ConfigDict(dict(
        levels=DEFAULT_LEVELS, start_level=0, threshold=0.92, min_episodes=4096,
    ))
    # Fixed-task overrides (evaluation): set to pin the button diameter / tolerance / stage.
    c.target = config_dict.ConfigDict(dict(
        width_mm=config_dict.placeholder(float),
        tolerance_mm=config_dict.placeholder(float),
        margin_mm=1.0,                    # keep the whole button this far inside the screen
        # Training emphasis: with probability focus_prob the tap's target (a swipe's end
        # point: the nearest a swipe of the drawn direction and length can end) is drawn from
        # focus_box_mm = (x0, y0, x1, y1), phone frame mm, instead of the whole screen.
        focus_prob=0.0,
        focus_box_mm=config_dict.placeholder(tuple),
    ))
    c.swipe = config_dict.ConfigDict(dict(
        min_length_mm=20.0, max_length_mm=100.0, region_radius_mm=8.0,
    ))
    # Training exploration (l2m_jax.starts): with probability start.prob a fresh (not chained)
    # episode begins from one of a set of in-range postures held still over the screen instead
    # of the rest pose; start.postures: the set's .npz (None: the scene's
    # mjcf/start_postures/{posture}_{hand}.npz). Evaluation always starts from rest.
    c.start = config_dict.ConfigDict(dict(prob=0.0, postures=config_dict.placeholder(str)))
    c.rest_control = "hold"               # hold: activations that hold the start pose | zero
    c.chain_prob = 0.5                    # after a success, continue from where it ended
    c.bounds = (0.10, 0.16, 0.20)         # out-of-bounds box around the phone, phone frame (m)
    c.obs_time = True                     # append the elapsed fraction of the episode
    c.obs_control = True                  # append the relative control state u (efference copy)
    # append the goal's offset from the fingertip's underside in the phone frame (mm,
    # tanh-squashed at GOAL_OFFSET_MM): 5-10x the resolution near the goal of the reference's
    # world-box positions. Not in the reference; off for the shipped policies.
    c.obs_goal_offset = False
    return c


# The scene of policies exported before the contact settings were part of the config
# (2026-12-13): MuJoCo's default contact softness and a screen slab as thick as the phone.
LEGACY_SCENE = {"contact_solref": (0.02, 1.0), "contact_solimp": (0.9, 0.95, 0.001, 0.5, 2.0),
                "screen_depth_mm": 2.0}


def scene_config(cfg) -> scene.SceneConfig:
    s = cfg.scene
    return scene.SceneConfig(
        posture=s.posture, hand=s.hand, fingertip_radius=s.fingertip_radius,
        timestep=cfg.sim_dt, solver=s.solver, iterations=s.iterations,
        ls_iterations=s.ls_iterations, tolerance=s.tolerance, table_contact=s.table_contact,
        contact_solref=tuple(s.contact_solref), contact_solimp=tuple(s.contact_solimp),
        screen_depth_mm=s.screen_depth_mm,
        phone_pos=tuple(s.phone_pos) if s.phone_pos is not None else None,
        phone_tilt=s.phone_tilt)
