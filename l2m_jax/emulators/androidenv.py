"""Adapter over DeepMind's AndroidEnv: a real Android app (emulator or device) as the screen.

``android-env`` is an optional extra (``pip install "l2m-jax[android]"``) and is imported only
when an :class:`AndroidEnvEmulator` is built.

Mapping (AndroidEnv 1.3): ``touch_down`` and ``touch_move`` send ``{"action_type": TOUCH (0),
"touch_position": (x / w, y / h)}``, ``touch_up`` sends LIFT (1) at its point; ``touch_position``
is ordered (x, y) in [0, 1]. AndroidEnv turns it back into pixels with ``int(p * size)``, so the
adapter sends the centre of the pixel that contains (x, y), ``(floor(x) + 0.5) / w``: the app
receives exactly pixel ``floor(x)`` (AndroidEnv has no sub-pixel touches), where plain ``x / w``
could round down to the pixel before. ``frame()`` is the last observation's ``pixels``;
:meth:`AndroidEnvEmulator.refresh` sends REPEAT (2), which sends nothing to the device but
fetches a new screenshot (the app answers a touch asynchronously, so the frame right after a
touch may not show the response yet).

The app decides what a touch does, so ``on_tap``/``on_swipe`` do nothing here; gestures are
still recognised and logged by the base class. ``element_at`` returns None unless a view
hierarchy (a list of :class:`~l2m_jax.emulators.base.Element`, or a callable returning one) is
given. ``state`` is a hash of the current pixels.
"""

from __future__ import annotations

import hashlib
import math
import os
from typing import Any, Callable, Hashable, Sequence

import numpy as np

from .base import Element, Emulator, as_uint8_rgb, readonly

TOUCH, LIFT, REPEAT = 0, 1, 2

_INSTALL_HINT = 'pip install "l2m-jax[android]"'


def require_android_env():
    """Import android_env, or raise an ImportError that says how to install it."""
    try:
        import android_env  # noqa: F401
        from android_env.components import config_classes  # noqa: F401
    except ImportError as e:
        raise ImportError(
            "the AndroidEnv emulator needs the optional dependency 'android-env', which is not "
            f"installed ({e}). Install it with: {_INSTALL_HINT}") from e
    return android_env


def build_android_env(simulator: Any, *, task: Any = None, coordinator_config: Any = None,
                      task_manager_config: Any = None):
    """An ``AndroidEnv`` on a given simulator, wired like ``android_env.loader.load`` (1.3.0)
    does it, but with the task given as a ``task_pb2.Task`` (default: an empty task, no
    rewards, no episode end) instead of a file, and without importing the emulator module."""
    require_android_env()
    from android_env import environment
    from android_env.components import config_classes
    from android_env.components import coordinator as coordinator_lib
    from android_env.components import device_settings as device_settings_lib
    from android_env.components import task_manager as task_manager_lib
    from android_env.proto import task_pb2

    if task is None:
        task = task_pb2.Task(id="l2m_screen_mirror", name="l2m screen mirror",
                             description="no rewards, no episode end: driven by l2m-jax")
    task_manager = task_manager_lib.TaskManager(
        task, config=task_manager_config or config_classes.TaskManagerConfig())
    device_settings = device_settings_lib.DeviceSettings(simulator)
    coordinator = coordinator_lib.Coordinator(
        simulator, task_manager, device_settings=device_settings,
        config=coordinator_config or config_classes.CoordinatorConfig())
    return environment.AndroidEnv(simulator=simulator, coordinator=coordinator,
                                  task_manager=task_manager)


class AndroidEnvEmulator(Emulator):
    """The :class:`~l2m_jax.emulators.base.Emulator` interface over an AndroidEnv environment.

    Args:
      env: a dm_env-style AndroidEnv (``reset()``, ``step(action)``, observations with
        ``pixels``). Build one with :meth:`fake`, :meth:`from_avd` or :meth:`from_config`.
      view_hierarchy: elements for :meth:`element_at`: a sequence of ``Element`` or a callable
        ``(emulator) -> sequence of Element`` (e.g. parsing ``uiautomator dump``). Default: none.
      tap_threshold_px: see the base class.
      reset: call ``env.reset()`` now (needed for the first frame).

    ``actions`` lists every action sent to the environment as ``(action_type, (nx, ny))``.
    """

    def __init__(self, env: Any, *, view_hierarchy: Sequence[Element] |
                 Callable[["AndroidEnvEmulator"], Sequence[Element]] | None = None,
                 tap_threshold_px: float | None = None, reset: bool = True):
        super().__init__(tap_threshold_px=tap_threshold_px)
        self.env = env
        self.view_hierarchy = view_hierarchy
        self.actions: list[tuple[int, tuple[float, float]]] = []
        self.timestep = None
        self.episode_resets = 0
        self._pixels: np.ndarray | None = None
        self._hash: tuple[int, str] | None = None
        self._needs_reset = False
        if reset:
            self._observe(self.env.reset())

    # ---- constructors ------------------------------------------------------------------------

    @classmethod
    def fake(cls, screen_size: tuple[int, int] = (1080, 2400), *, simulator: Any = None,
             **kwargs) -> "AndroidEnvEmulator":
        """On AndroidEnv's ``FakeSimulator`` (random pixels, touches discarded): for plumbing
        tests without an Android emulator. ``screen_size`` is (width, height); ``simulator``
        replaces the FakeSimulator (e.g. a subclass that records touches)."""
        require_android_env()
        if simulator is None:
            from android_env.components import config_classes
            from android_env.components.simulators.fake import fake_simulator

            w, h = int(screen_size[0]), int(screen_size[1])
            simulator = fake_simulator.FakeSimulator(
                config_classes.FakeSimulatorConfig(screen_dimensions=(h, w)))   # (H, W)
        return cls(build_android_env(simulator), **kwargs)

    @classmethod
    def from_avd(cls, avd_name: str, *, android_sdk_root: str = "~/Android/Sdk",
                 android_avd_home: str = "~/.android/avd", emulator_path: str | None = None,
                 adb_path: str | None = None, run_headless: bool = True,
                 snapshot_name: str = "", adb_port: int = 0, emulator_console_port: int = 0,
                 grpc_port: int = 0, show_status_bar: bool = True,
                 show_navigation_bar: bool = True, show_touches: bool = False,
                 task: Any = None, **kwargs) -> "AndroidEnvEmulator":
        """Launch (or, with all three ports set, attach to) an Android Emulator AVD.

        Needs the Android SDK (emulator, platform-tools, a system image and an AVD) and KVM;
        see docs/emulators.md. The status and navigation bars are shown (AitW's home/back
        buttons live in the navigation bar) and the touch markers hidden, by default.
        """
        require_android_env()
        from android_env.components import config_classes
        try:
            from android_env.components.simulators.emulator import emulator_simulator
        except ImportError as e:
            raise ImportError(
                f"android_env's emulator module failed to import ({e}); android-env 1.3.0 "
                "uses 'immutabledict' without declaring it: pip install immutabledict") from e

        sdk = os.path.expanduser(android_sdk_root)
        launcher = config_classes.EmulatorLauncherConfig(
            avd_name=avd_name, android_sdk_root=sdk,
            android_avd_home=os.path.expanduser(android_avd_home),
            emulator_path=os.path.expanduser(emulator_path or os.path.join(sdk, "emulator",
                                                                           "emulator")),
            run_headless=run_headless, snapshot_name=snapshot_name, adb_port=adb_port,
            emulator_console_port=emulator_console_port, grpc_port=grpc_port)
        adb = config_classes.AdbControllerConfig(
            adb_path=os.path.expanduser(adb_path or os.path.join(sdk, "platform-tools", "adb")))
        simulator = emulator_simulator.EmulatorSimulator(
            config=config_classes.EmulatorConfig(emulator_launcher=launcher, adb_controller=adb))
        coordinator = config_classes.CoordinatorConfig(
            device_settings=config_classes.DeviceSettingsConfig(
                show_touches=show_touches, show_pointer_location=False,
                show_status_bar=show_status_bar, show_navigation_bar=show_navigation_bar))
        return cls(build_android_env(simulator, task=task, coordinator_config=coordinator),
                   **kwargs)

    @classmethod
    def from_config(cls, config: Any, **kwargs) -> "AndroidEnvEmulator":
        """Through ``android_env.loader.load(config)`` (an ``AndroidEnvConfig``)."""
        require_android_env()
        from android_env import loader

        return cls(loader.load(config), **kwargs)

    # ---- Emulator ----------------------------------------------------------------------------

    @property
    def screen_size(self) -> tuple[int, int]:
        if self._pixels is None:
            raise RuntimeError("no observation yet: call reset() first")
        return (int(self._pixels.shape[1]), int(self._pixels.shape[0]))

    def frame(self) -> np.ndarray:
        if self._pixels is None:
            raise RuntimeError("no observation yet: call reset() first")
        return self._pixels

    @property
    def state(self) -> Hashable:
        """A content hash of the current frame (None before the first observation)."""
        if self._pixels is None:
            return None
        if self._hash is None or self._hash[0] != self._frame_id:
            digest = hashlib.blake2b(self._pixels.tobytes(), digest_size=8).hexdigest()
            self._hash = (self._frame_id, digest)
        return self._hash[1]

    def elements(self) -> Sequence[Element]:
        vh = self.view_hierarchy
        if vh is None:
            return ()
        return tuple(vh(self) if callable(vh) else vh)

    def _reset(self) -> None:
        self._needs_reset = False
        self.actions = []
        self._observe(self.env.reset())

    def _on_down(self, x: float, y: float) -> None:
        self._send(TOUCH, x, y)

    def _on_move(self, x: float, y: float) -> None:
        self._send(TOUCH, x, y)

    def _on_up(self, x: float, y: float) -> None:
        self._send(LIFT, x, y)

    def refresh(self) -> np.ndarray:
        """Fetch a new screenshot without touching (AndroidEnv's REPEAT action; sends nothing
        to the device). Returns the frame."""
        if self.touching:
            raise RuntimeError("refresh() while a touch is down would repeat the TOUCH; "
                               "call touch_move instead")
        last = self.actions[-1][1] if self.actions else (0.0, 0.0)
        self._step(REPEAT, last)
        return self.frame()

    def close(self) -> None:
        close = getattr(self.env, "close", None)
        if close is not None:
            close()

    # ---- plumbing ----------------------------------------------------------------------------

    def normalise(self, x: float, y: float) -> tuple[float, float]:
        """Pixels -> AndroidEnv's touch_position (x, y) in [0, 1]: the centre of the pixel."""
        w, h = self.screen_size
        px = min(max(math.floor(x), 0), w - 1)
        py = min(max(math.floor(y), 0), h - 1)
        return ((px + 0.5) / w, (py + 0.5) / h)

    def _send(self, action_type: int, x: float, y: float) -> None:
        self._step(action_type, self.normalise(x, y))

    def _step(self, action_type: int, pos: tuple[float, float]) -> None:
        if self._needs_reset:
            # AndroidEnv answers the step after a LAST timestep with a reset and drops the
            # action; reset explicitly so that the touch reaches the device.
            self._needs_reset = False
            self.episode_resets += 1
            self._observe(self.env.reset())
        action = {"action_type": np.array(action_type, dtype=np.int32),
                  "touch_position": np.array(pos, dtype=np.float32)}
        self.actions.append((int(action_type), (float(pos[0]), float(pos[1]))))
        self._observe(self.env.step(action))

    def _observe(self, timestep: Any) -> None:
        self.timestep = timestep
        obs = getattr(timestep, "observation", None)
        pixels = None if obs is None else obs.get("pixels")
        if pixels is not None:
            new = readonly(as_uint8_rgb(pixels, "AndroidEnv observation 'pixels'"))
            if self._pixels is None or not np.array_equal(new, self._pixels):
                self._pixels = new
                self._mark_frame_changed()
        last = getattr(timestep, "last", None)
        if callable(last) and last():
            self._needs_reset = True
