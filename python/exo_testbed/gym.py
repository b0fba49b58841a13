"""A Gymnasium environment of the exoskeleton with a strapped-in limb:
``ExoEnv`` (registered as ``ExoTestbed-v0``).

Each step is one control period h of the scenario (0.01 s by default) of the
testbed's own loop: the action passes through the same safety monitor and
soft start and stop as a controller's command in ``testbed run``, on either
plant, with the scenario's disturbances, subject and contact.

Observation (float32, 10 entries, units as the testbed's, ``(hip, knee)``
each): ``theta`` (rad), ``theta_dot`` (rad/s), the reference ``theta_r``
(rad) and ``theta_dot_r`` (rad/s), and the measured strap torque ``tau_hr``
(N·m; 0 where the backend has no strap sensors).

Action: the joint torques, N·m, within the URDF's effort limits
(``action="torque"``), or normalised to them, [-1, 1] (``"normalized"``).

Reward per step: ``-(error_weight * (e_hip² + e_knee²) + effort_weight *
(tau_hip² + tau_knee²))``, e = θr − θ in rad at the new observation and τ the
torque commanded, N·m.

An episode is the scenario's whole plan (soft start, the gait, soft stop).
A safety stop (or any other stop) ends it as ``terminated``, with its words
in ``info["stop"]`` and its reason in ``info["stop_reason"]``; the plan's
end is ``truncated``. ``reset(seed=...)`` sets the encoder noise's seed
(``[sensors] seed``) and, with ``randomize_subject=True``, draws the subject
from ``[cohort]`` with the same seed: the same seed, the same episode.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import Scenario, _native, _result, _scenario, effort_limits

OBSERVATION = (
    "theta_hip",
    "theta_knee",
    "theta_dot_hip",
    "theta_dot_knee",
    "theta_r_hip",
    "theta_r_knee",
    "theta_dot_r_hip",
    "theta_dot_r_knee",
    "tau_hr_hip",
    "tau_hr_knee",
)


def observation(reference, measurement) -> np.ndarray:
    """The environment's observation of one period (see the module's
    docstring): what a Python controller's ``update`` is given, as the
    policy sees it."""
    qd = measurement.theta_dot if measurement.theta_dot is not None else (0.0, 0.0)
    hr = tuple(0.0 if np.isnan(x) else x for x in measurement.tau_hr)
    return np.array(
        (*measurement.theta, *qd, *reference.theta, *reference.theta_dot, *hr),
        dtype=np.float32,
    )


class ExoEnv(gym.Env):
    """The exo on the scenario's plant, stepped one control period at a time."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Any = None,
        *,
        urdf: Optional[str] = None,
        action: str = "torque",
        error_weight: float = 1.0,
        effort_weight: float = 1e-4,
        randomize_subject: bool = False,
    ):
        if action not in ("torque", "normalized"):
            raise ValueError(f"action {action!r}: 'torque' (N·m) or 'normalized' ([-1, 1])")
        self.scenario: Scenario = _scenario(scenario)
        self.urdf = urdf
        self.effort = np.array(effort_limits(urdf), dtype=np.float64)
        self.normalized = action == "normalized"
        self.error_weight = float(error_weight)
        self.effort_weight = float(effort_weight)
        self.randomize_subject = randomize_subject
        high = np.ones(2) if self.normalized else self.effort
        self.action_space = spaces.Box(-high.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBSERVATION),), dtype=np.float32)
        self._episode = None
        self._last = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self.close()
        sc = self.scenario
        if seed is not None:
            seed = int(seed) & ((1 << 63) - 1)
            sc = sc.set({"sensors.seed": seed})
            if self.randomize_subject:
                sc = Scenario(_native.draw_subject(sc._native, seed))
        self._episode = _native.Episode(sc._native, self.urdf)
        first = self._episode.observe()
        if first is None:
            raise RuntimeError("the run ended before its first sample: " + str(self._episode.result()["stop"]))
        self._last = first
        return observation(*first), {"t": first[1].t}

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("call reset() first")
        tau = np.asarray(action, dtype=np.float64).reshape(2)
        if self.normalized:
            tau = tau * self.effort
        nxt = self._episode.step(float(tau[0]), float(tau[1]))
        effort = self.effort_weight * float(tau @ tau)
        if nxt is None:
            result = _result(self._episode.result())
            info = {"stop": result.stop, "stop_reason": result.stop_reason, "result": result}
            terminated = result.stop is not None
            self._episode = None
            obs = observation(*self._last)
            return obs, -effort, terminated, not terminated, info
        self._last = nxt
        obs = observation(*nxt)
        e = obs[4:6].astype(np.float64) - obs[0:2]
        reward = -(self.error_weight * float(e @ e) + effort)
        return obs, reward, False, False, {"t": nxt[1].t}

    def close(self):
        if self._episode is not None:
            self._episode.close()
            self._episode = None


def as_controller(policy, name: str = "policy"):
    """A policy (observation array → action, as ``ExoEnv`` gives and takes
    them, torques in N·m) as a Python controller for ``exo_testbed.run``, so
    that a learned policy is judged by the same metrics and report as
    TSC-LADRC."""

    class Policy:
        def __init__(self):
            self.name = name

        def update(self, dt, reference, measurement):
            a = np.asarray(policy(observation(reference, measurement)), dtype=np.float64)
            return (float(a[0]), float(a[1]))

    return Policy()


gym.register(id="ExoTestbed-v0", entry_point="exo_testbed.gym:ExoEnv")
