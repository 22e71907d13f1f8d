"""The Log2Motion scene: myoArm (from `myo-sim`) at a table with a phone, composed with MjSpec.

One scene, two compiled forms:

* :func:`cpu_model` -- the full model with visuals (bone meshes, textures), for CPU MuJoCo
  replay and rendering;
* :func:`mjx_model` -- the same scene without what MJX does not need (visual meshes, textures),
  every body's mass and inertia copied over explicitly first, so the dynamics are unchanged.

Contacts: only the ones that matter for touch interaction are kept, as explicit pairs that MJX
supports (sphere-box): a fingertip sphere on the index distal phalanx against the screen, the
table and (handheld) the wall behind the phone. Everything else in the arm is made
non-colliding; `docs/scene.md` says what was left out and why.

The *phone frame* used everywhere in l2m-jax: origin at the centre of the screen surface, x to
the screen's right, y to the screen's top, z out of the screen, in metres (millimetres where a
name says so). Screen pixels have x to the right and y down from the top-left corner.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import os
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np

MJCF_DIR = Path(__file__).resolve().parent.parent / "mjcf"
if not MJCF_DIR.exists():  # installed non-editable: the scene pieces ship as package data
    MJCF_DIR = Path(__file__).resolve().parent / "mjcf"

ARM_MODEL = "myoarm_r"
FINGERTIP_BODY = "distph2_r"
FINGERTIP_SITE = "IFtip_r"
FINGERTIP_GEOM = "fingertip"

# Hand muscles held constant to keep a pointing hand (REFERENCE.md, "Control").
MASKED_MUSCLES_LOW = ("FDS2", "FDP2", "EDC5", "EDC4", "EDC3", "EDM", "EPB", "APL", "LU_RB2",
                      "UI_UB2", "UI_UB3", "UI_UB4", "UI_UB5", "RI3", "RI4", "RI5")
MASKED_MUSCLES_HIGH = ("FDS5", "FDS4", "FDS3", "FDP5", "FDP4", "FDP3", "EDC2", "OP", "LU_RB3",
                       "LU_RB4", "LU_RB5")
MASK_U_LOW = -0.7
MASK_U_HIGH = 0.7773

# Joints of the hand distal to the wrist: locked in the pointing posture by hand="locked".
HAND_JOINTS = ("cmc_flexion", "cmc_abduction", "mp_flexion", "ip_flexion", "mcp2_flexion",
               "mcp2_abduction", "pm2_flexion", "md2_flexion", "mcp3_flexion", "mcp3_abduction",
               "pm3_flexion", "md3_flexion", "mcp4_flexion", "mcp4_abduction", "pm4_flexion",
               "md4_flexion", "mcp5_flexion", "mcp5_abduction", "pm5_flexion", "md5_flexion")


@dataclasses.dataclass(frozen=True)
class Phone:
    """Phone geometry. Defaults: the reference (Pixel-6-like) phone of REFERENCE.md."""

    screen_w_mm: float = 66.6
    screen_h_mm: float = 148.0
    width_px: int = 1080
    height_px: int = 2400
    bezel_mm: float = 2.0
    thickness_mm: float = 2.0
    grid_mm: float = 1.25          # touch-sensor pitch
    friction: tuple[float, float, float] = (0.2, 0.001, 0.0001)

    @property
    def half_extent(self) -> np.ndarray:
        """Half width and half height of the screen, metres."""
        return np.array([self.screen_w_mm, self.screen_h_mm]) / 2000.0

    @property
    def grid_shape(self) -> tuple[int, int]:
        """Number of sensor cells along x and y (54 x 119 for the default phone)."""
        return (int(np.ceil(self.screen_w_mm / self.grid_mm - 1e-9)),
                int(np.ceil(self.screen_h_mm / self.grid_mm - 1e-9)))


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """Everything that changes the compiled scene. Hashable, so scenes are cached per config."""

    posture: str = "flat"                 # "flat" or "handheld" (mjcf/postures.json)
    phone: Phone = Phone()
    phone_pos: tuple[float, float, float] | None = None   # override the posture's placement
    phone_tilt: float | None = None                       # radians about world x
    hand: str = "full"                    # "full": 38 joints, 63 muscles; "locked": hand rigid
    fingertip_radius: float = 0.006
    timestep: float = 0.002
    solver: str = "newton"                # newton | cg
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-8
    table_contact: bool = True
    # Fingertip contacts (screen, table, wall). MuJoCo's defaults, (0.02, 1) and
    # (0.9, 0.95, 0.001, 0.5, 2), let muscle forces press the 6 mm fingertip 5 mm into the screen
    # and through a 2 mm phone; a time constant of 2 physics steps is the stiffest MuJoCo advises.
    contact_solref: tuple[float, float] = (0.004, 1.0)
    contact_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    screen_depth_mm: float = 30.0         # depth of the screen's collision slab below its surface


def load_postures() -> dict:
    with open(MJCF_DIR / "postures.json") as f:
        return json.load(f)


def posture_placement(cfg: SceneConfig) -> dict:
    doc = load_postures()["postures"]
    if cfg.posture not in doc:
        raise ValueError(f"unknown posture {cfg.posture!r}; known: {sorted(doc)}")
    p = dict(doc[cfg.posture])
    if cfg.phone_pos is not None:
        p["phone_pos"] = list(cfg.phone_pos)
    if cfg.phone_tilt is not None:
        p["phone_tilt"] = float(cfg.phone_tilt)
    return p


def rest_point_mm(posture: str, k: int = 0) -> tuple[float, float]:
    """The k-th rest position between actions (phone frame, mm; they alternate), beside the
    screen on the user's side (reference implementation, REFERENCE.md "Fingertip")."""
    points = load_postures()["postures"][posture]["rest_positions_mm"]
    x, y = points[k % len(points)]
    return float(x), float(y)


def phone_rotation(tilt: float) -> np.ndarray:
    """World-from-phone rotation: yaw by pi (screen top away from the user), then tilt about x."""
    c, s = np.cos(tilt), np.sin(tilt)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    rz = np.diag([-1.0, -1.0, 1.0])
    return rx @ rz


def _mat2quat(mat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(mat, dtype=np.float64).reshape(9))
    return q


def _arm_joint(spec_or_model_names, name: str) -> str:
    """myo-sim names most joints with an `_r` suffix, not all: resolve a reference name."""
    if name + "_r" in spec_or_model_names:
        return name + "_r"
    if name in spec_or_model_names:
        return name
    raise KeyError(f"joint {name!r} not found in the arm model")


@contextlib.contextmanager
def _quiet():
    """Silence MuJoCo's 'empty prefix' attach warning (printed from C and raised in Python):
    our scene pieces are attached without a prefix on purpose, so their names stay plain."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Attaching a spec with an empty prefix")
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):  # no real stderr (e.g. captured): nothing to silence
            yield
            return
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 2)
                yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _load_arm() -> mujoco.MjSpec:
    import myo_sim
    return myo_sim.load_spec(ARM_MODEL)


def start_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The reference start pose mapped by joint name onto `model`, clipped into joint ranges.

    Joints missing from the model (locked hand) are skipped."""
    pose = load_postures()["start_pose"]
    names = {model.joint(i).name: i for i in range(model.njnt)}
    q = model.qpos0.copy()
    for ref_name, value in pose.items():
        try:
            jn = _arm_joint(names, ref_name)
        except KeyError:
            continue
        j = names[jn]
        if model.jnt_limited[j]:
            lo, hi = model.jnt_range[j]
            value = float(np.clip(value, lo, hi))
        q[model.jnt_qposadr[j]] = value
    return q


def _strip_collisions(spec: mujoco.MjSpec) -> None:
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
    for p in list(spec.pairs):
        spec.delete(p)
    for e in list(spec.excludes):
        spec.delete(e)


def _add_scene_pieces(spec: mujoco.MjSpec, cfg: SceneConfig, place: dict) -> None:
    ph = cfg.phone
    # table
    table = mujoco.MjSpec.from_file(str(MJCF_DIR / "table.xml"))
    frame = spec.worldbody.add_frame(pos=place["table_pos"])
    frame.attach_body(table.body("table"), "", "")
    # phone, sized from cfg.phone
    phone = mujoco.MjSpec.from_file(str(MJCF_DIR / "phone.xml"))
    hw, hh, t = ph.screen_w_mm / 2000, ph.screen_h_mm / 2000, ph.thickness_mm / 1000
    b = ph.bezel_mm / 1000
    for g in phone.geoms:
        if g.name == "screen":
            # top face = the screen surface; the collision slab reaches screen_depth_mm below it
            # (into the table, where nothing else collides) so that a fingertip pressed into a
            # thin phone cannot pass the box's mid-plane and be pushed out through the back
            depth = max(cfg.screen_depth_mm / 1000, t)
            g.size = [hw, hh, depth / 2]
            g.pos = [0, 0, t - depth / 2]
            g.friction = list(ph.friction)
        elif g.name == "bezel":
            g.size = [hw + b, hh + b, t / 2 * 0.95]
            g.pos = [0, 0, t / 2 * 0.95]
        elif g.name == "display":
            g.size = [hw, hh, 1e-5]
            g.pos = [0, 0, t + 1e-5]
    phone.site("screen_centre").pos = [0, 0, t]
    # looks straight down at the screen: image right = screen right, image up = screen top
    phone.body("phone").add_camera(name="phone_top", pos=[0, 0, t + 0.30], xyaxes=[1, 0, 0, 0, 1, 0],
                                   fovy=30)
    quat = _mat2quat(phone_rotation(place["phone_tilt"]))
    frame = spec.worldbody.add_frame(pos=place["phone_pos"], quat=quat)
    frame.attach_body(phone.body("phone"), "", "")
    # the arm working the phone, from the front right, for videos
    spec.worldbody.add_camera(name="overview", pos=[-0.42, -0.62, 1.42], fovy=50,
                              xyaxes=[0.7504, -0.661, 0.0, 0.3123, 0.3545, 0.8814])
    if place.get("wall"):
        wall = mujoco.MjSpec.from_file(str(MJCF_DIR / "wall.xml"))
        # just behind the phone, parallel to it
        offset = phone_rotation(place["phone_tilt"]) @ np.array([0, 0, -0.012])
        frame = spec.worldbody.add_frame(pos=list(np.asarray(place["phone_pos"]) + offset), quat=quat)
        frame.attach_body(wall.body("wall"), "", "")


def _add_fingertip(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    body = spec.body(FINGERTIP_BODY)
    site = spec.site(FINGERTIP_SITE)
    body.add_geom(name=FINGERTIP_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                  size=[cfg.fingertip_radius, 0, 0], pos=list(site.pos), mass=0.0, density=0.0,
                  contype=0, conaffinity=0, group=4, rgba=[0.9, 0.6, 0.5, 0.4],
                  friction=[1.0, 0.005, 0.0001])


def _add_pairs(spec: mujoco.MjSpec, cfg: SceneConfig, place: dict) -> None:
    others = ["screen"]
    if cfg.table_contact:
        others.append("table_top")
    if place.get("wall"):
        others.append("wall")
    for other in others:
        spec.add_pair(name=f"fingertip_{other}", geomname1=FINGERTIP_GEOM, geomname2=other,
                      condim=3, solref=list(cfg.contact_solref), solimp=list(cfg.contact_solimp),
                      friction=[0.2, 0.2, 0.001, 0.0001, 0.0001] if other == "screen"
                      else [1, 1, 0.005, 0.0001, 0.0001])


def _set_options(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    o = spec.option
    o.timestep = cfg.timestep
    o.solver = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}[cfg.solver]
    o.iterations = cfg.iterations
    o.ls_iterations = cfg.ls_iterations
    o.tolerance = cfg.tolerance
    o.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL


def _rot_about(axis: np.ndarray, angle: float) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, dtype=np.float64), float(angle))
    return q


def _quat_mul(a, b):
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def _rotate(q, v):
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, float), np.asarray(q, float))
    return out


def _lock_hand(spec: mujoco.MjSpec) -> None:
    """Weld the hand joints in the start pose: bake each hinge rotation into its body frame,
    delete the joints, then delete the masked hand muscles (their only job, holding the
    pointing hand, is done by the lock) and the muscles that no longer move any joint, with
    their tendons."""
    model = spec.compile()
    q = start_qpos(model)
    names = {model.joint(i).name for i in range(model.njnt)}
    lock = {_arm_joint(names, n) for n in HAND_JOINTS}
    by_body: dict[int, list[int]] = {}
    for j in range(model.njnt):
        if model.joint(j).name in lock:
            by_body.setdefault(int(model.jnt_bodyid[j]), []).append(j)
    for bid, joints in by_body.items():
        pos, quat = model.body_pos[bid].copy(), model.body_quat[bid].copy()
        for j in sorted(joints):
            # frame of the body after joint j: anchor fixed, rotated about the joint axis
            anchor = pos + _rotate(quat, model.jnt_pos[j])
            angle = q[model.jnt_qposadr[j]] - model.qpos0[model.jnt_qposadr[j]]
            quat = _quat_mul(quat, _rot_about(model.jnt_axis[j], angle))
            pos = anchor - _rotate(quat, model.jnt_pos[j])
        body = spec.body(model.body(bid).name)
        body.pos = list(pos)
        body.quat = list(quat)
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    for jn in lock:
        spec.delete(spec.joint(jn))
    # muscles with no moment arm on any remaining dof
    locked = spec.compile()
    d = mujoco.MjData(locked)
    d.qpos[:] = start_qpos(locked)
    mujoco.mj_forward(locked, d)
    moment = np.zeros((locked.nu, locked.nv))
    mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr,
                            d.moment_colind)
    masked = set(MASKED_MUSCLES_LOW) | set(MASKED_MUSCLES_HIGH)
    dead = [i for i in range(locked.nu)
            if np.abs(moment[i]).max() < 1e-9 or locked.actuator(i).name in masked]
    for i in dead:
        act = spec.actuator(locked.actuator(i).name)
        tendon_name = act.target
        spec.delete(act)
        if spec.tendon(tendon_name) is not None:
            spec.delete(spec.tendon(tendon_name))


def build_spec(cfg: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """The whole scene as an editable MjSpec, with visuals."""
    if cfg.hand not in ("full", "locked"):
        raise ValueError(f"hand must be 'full' or 'locked', not {cfg.hand!r}")
    place = posture_placement(cfg)
    with _quiet():
        spec = _load_arm()
        spec.modelname = f"l2m_{cfg.posture}_{cfg.hand}"
        _strip_collisions(spec)
        if cfg.hand == "locked":
            _lock_hand(spec)
        _add_fingertip(spec, cfg)
        _add_scene_pieces(spec, cfg, place)
        _add_pairs(spec, cfg, place)
        _set_options(spec, cfg)
    return spec


def _explicit_inertia(spec: mujoco.MjSpec, model: mujoco.MjModel) -> None:
    for i in range(1, model.nbody):
        b = spec.body(model.body(i).name)
        b.explicitinertial = True
        b.mass = float(model.body_mass[i])
        b.ipos = list(model.body_ipos[i])
        b.iquat = list(model.body_iquat[i])
        b.inertia = list(model.body_inertia[i])
        b.fullinertia = [np.nan] * 6
        b.ialt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def _strip_visuals(spec: mujoco.MjSpec) -> None:
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
    for m in list(spec.meshes):
        spec.delete(m)
    for mat in list(spec.materials):
        mat.textures = [""] * len(mat.textures)
    for t in list(spec.textures):
        spec.delete(t)
    for s in list(spec.skins):
        spec.delete(s)


@functools.lru_cache(maxsize=8)
def cpu_model(cfg: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """Full model with visuals, for CPU MuJoCo replay and rendering (cached; treat read-only)."""
    spec = build_spec(cfg)
    with _quiet():
        return spec.compile()


@functools.lru_cache(maxsize=8)
def mjx_model(cfg: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """The same scene stripped for MJX: no meshes or textures, inertias made explicit first."""
    full = cpu_model(cfg)
    spec = build_spec(cfg)
    _explicit_inertia(spec, full)
    _strip_visuals(spec)
    with _quiet():
        return spec.compile()


@dataclasses.dataclass(frozen=True)
class SceneIndex:
    """Indices and constants of a compiled scene that the environment and runner need."""

    nq: int
    nv: int
    nu: int
    fingertip_geom: int
    fingertip_body: int
    fingertip_site: int
    screen_geom: int
    phone_pos: np.ndarray        # world position of the screen centre (surface)
    phone_rot: np.ndarray        # world-from-phone rotation (3x3)
    start_qpos: np.ndarray
    muscle_names: tuple[str, ...]
    masked: np.ndarray           # bool per actuator: held constant
    mask_u: np.ndarray           # the constant relative-control value of masked muscles (0 elsewhere)
    free_actuators: np.ndarray   # indices of policy-driven actuators
    fmax: np.ndarray             # muscle peak force, N


def scene_index(model: mujoco.MjModel) -> SceneIndex:
    names = tuple(model.actuator(i).name for i in range(model.nu))
    masked = np.array([n in MASKED_MUSCLES_LOW or n in MASKED_MUSCLES_HIGH for n in names])
    mask_u = np.array([MASK_U_LOW if n in MASKED_MUSCLES_LOW else
                       MASK_U_HIGH if n in MASKED_MUSCLES_HIGH else 0.0 for n in names])
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "screen_centre")
    fmax = model.actuator_gainprm[:, 2].copy()
    if np.any(fmax <= 0):
        bad = [names[i] for i in np.flatnonzero(fmax <= 0)]
        raise ValueError(f"muscles without an explicit peak force (gainprm[2]): {bad}")
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FINGERTIP_GEOM)
    return SceneIndex(
        nq=model.nq, nv=model.nv, nu=model.nu,
        fingertip_geom=gid,
        fingertip_body=int(model.geom_bodyid[gid]),
        fingertip_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, FINGERTIP_SITE),
        screen_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "screen"),
        phone_pos=d.site_xpos[sid].copy(),
        phone_rot=d.site_xmat[sid].reshape(3, 3).copy(),
        start_qpos=start_qpos(model),
        muscle_names=names,
        masked=masked,
        mask_u=mask_u,
        free_actuators=np.flatnonzero(~masked),
        fmax=fmax,
    )
