"""Software emulators: the app side of the Screen Mirror.

The physics side draws :meth:`Emulator.frame` on the simulated phone and forwards the touch
sensor's events as ``touch_down`` / ``touch_move`` / ``touch_up`` (pixels, x right, y down).

- :class:`PrototypeEmulator`: a designer's prototype from a small JSON/YAML file;
- :class:`AitwReplayEmulator`: replay of a recorded (Android in the Wild) episode, with hit/miss
  judging against the logged touches;
- :class:`AndroidEnvEmulator`: a real Android app through DeepMind's AndroidEnv (optional extra
  ``l2m-jax[android]``, imported lazily).

No jax and no mujoco in this package. See docs/emulators.md.
"""

from __future__ import annotations

from typing import Any

from .aitw_replay import AitwReplayEmulator, Expected, ReplayStep, StepReport
from .androidenv import AndroidEnvEmulator, build_android_env, require_android_env
from .base import (DIRECTIONS, TAP_THRESHOLD_FRACTION, Element, Emulator, Gesture,
                   TouchRecord, TouchResult, classify_gesture)
from .prototype import (PrototypeEmulator, PrototypeError, load_prototype_spec,
                        validate_prototype_spec)

KINDS = ("prototype", "aitw", "android")


def make_emulator(kind: str, **kwargs: Any) -> Emulator:
    """Build an emulator by name.

    - ``"prototype"``: ``PrototypeEmulator(spec=path_or_dict, ...)`` (``path=`` also accepted);
    - ``"aitw"``: ``AitwReplayEmulator.from_episode(episode, ...)`` if ``episode=`` is given,
      else ``AitwReplayEmulator(steps, ...)``;
    - ``"android"``: ``AndroidEnvEmulator(env, ...)`` if ``env=`` is given, else
      ``AndroidEnvEmulator.from_avd(avd_name, ...)`` if ``avd_name=`` is given, else
      ``AndroidEnvEmulator.from_config(config, ...)`` if ``config=`` is given, else
      ``AndroidEnvEmulator.fake(screen_size, ...)`` (AndroidEnv's fake simulator).
    """
    k = str(kind).strip().lower()
    if k == "prototype":
        if "path" in kwargs:
            kwargs["spec"] = kwargs.pop("path")
        if "spec" not in kwargs:
            raise TypeError("make_emulator('prototype') needs spec= (a file path or a dict)")
        return PrototypeEmulator(kwargs.pop("spec"), **kwargs)
    if k == "aitw":
        if "episode" in kwargs:
            return AitwReplayEmulator.from_episode(kwargs.pop("episode"), **kwargs)
        if "steps" not in kwargs:
            raise TypeError("make_emulator('aitw') needs episode= or steps=")
        return AitwReplayEmulator(kwargs.pop("steps"), **kwargs)
    if k == "android":
        if "env" in kwargs:
            return AndroidEnvEmulator(kwargs.pop("env"), **kwargs)
        if "avd_name" in kwargs:
            return AndroidEnvEmulator.from_avd(kwargs.pop("avd_name"), **kwargs)
        if "config" in kwargs:
            return AndroidEnvEmulator.from_config(kwargs.pop("config"), **kwargs)
        return AndroidEnvEmulator.fake(**kwargs)
    raise ValueError(f"unknown emulator kind {kind!r}; expected one of {KINDS}")


__all__ = [
    "AitwReplayEmulator", "AndroidEnvEmulator", "DIRECTIONS", "Element", "Emulator", "Expected",
    "Gesture", "KINDS", "PrototypeEmulator", "PrototypeError", "ReplayStep", "StepReport",
    "TAP_THRESHOLD_FRACTION", "TouchRecord", "TouchResult", "build_android_env",
    "classify_gesture", "load_prototype_spec", "make_emulator", "require_android_env",
    "validate_prototype_spec",
]
