"""The policy runner: raw robot state -> observation, history, depth, GRU state -> ONNX -> joint targets.

One class drives every place a policy runs outside training (``vmts sim2sim``, ``vmts deploy`` on
the P1, a simulated P1 behind LimX's SDK), from the export folder alone (``policy.onnx`` and
``policy.json``, read by :func:`vmts.deploy.metadata.read_policy_metadata`). Each call of
:meth:`PolicyRunner.step` is one policy step: it builds o_t exactly as the training env did
(``policy.json`` ``observation``), keeps the proprioceptive history, the depth input
(:class:`vmts.deploy.depth.DepthInput`) and the GRU state, runs the graph and returns the joint
targets. The runner holds no safety logic: clipping to torque and joint limits and the watchdog
are the deploy layer's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vmts.deploy.depth import DepthInput
from vmts.deploy.metadata import MetadataError, PolicyMetadata, read_policy_metadata
from vmts.errors import ConfigError


@dataclass
class RobotState:
    """What the robot measures at a policy step, in the policy's joint order (``policy.json`` robot)."""

    joint_pos_rad: np.ndarray
    """[6] joint angles (rad)."""
    joint_vel_rad_s: np.ndarray
    """[6] joint velocities (rad/s)."""
    imu_quat_wxyz: np.ndarray
    """[4] base orientation, base to world, (w, x, y, z)."""
    gyro_rad_s: np.ndarray
    """[3] base angular velocity in the base frame (rad/s)."""
    command: np.ndarray
    """[3] (v_x, v_y) m/s in the yaw frame and the yaw rate (rad/s)."""


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """[3] the unit gravity direction (0, 0, -1) of the world in the base frame: R(q)^T (0, 0, -1)."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0:
        raise ConfigError(f"IMU quaternion {list(quat_wxyz)} has no rotation (norm {n})")
    w, x, y, z = w / n, x / n, y / n, z / n
    # third row of R(q) (world z in base coordinates), negated
    return -np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], dtype=np.float32)


class PolicyRunner:
    """Runs an exported policy step by step on raw robot state.

    Args:
        policy: The export folder (``policy.onnx`` + ``policy.json``) or ``policy.json``.
        joint_names: The robot's joint order; a policy of another order is refused.
        simulated: The robot is a simulation, which can hand a teacher its privileged inputs
            (:mod:`vmts.deploy.privileged`); a real robot cannot.

    Raises:
        MetadataError: ``policy.json`` is invalid, or the policy reads privileged inputs a robot
            does not measure (a teacher) and ``simulated`` is False.
    """

    def __init__(self, policy: str | Path, joint_names: tuple[str, ...] | None = None, simulated: bool = False) -> None:
        import onnxruntime as ort

        self.meta: PolicyMetadata = read_policy_metadata(policy, joint_names=joint_names)
        if not (self.meta.is_deployable or simulated):
            raise MetadataError(
                f"policy.json method {self.meta.method!r} reads privileged inputs a robot does not measure; "
                "deploy a student, PIE or Blind"
            )
        onnx = self.meta.path.with_name("policy.onnx")
        if not onnx.is_file():
            raise MetadataError(f"{onnx}: no such file (vmts export writes it beside policy.json)")
        options = ort.SessionOptions()
        options.intra_op_num_threads, options.inter_op_num_threads = 1, 1
        self.session = ort.InferenceSession(str(onnx), options, providers=["CPUExecutionProvider"])
        m = self.meta
        graph_inputs = tuple(i.name for i in self.session.get_inputs())
        if graph_inputs != m.input_names:
            raise MetadataError(
                f"{onnx} takes inputs {list(graph_inputs)}, but policy.json says {list(m.input_names)}: "
                "the two files are not one export"
            )
        self._outputs = [o.name for o in self.session.get_outputs()]
        sc = m.obs_scales
        self._scales = {
            "ang_vel": float(sc["ang_vel"]),
            "joint_pos": float(sc["joint_pos"]),
            "joint_vel": float(sc["joint_vel"]),
        }
        self.default_q = np.asarray(m.default_joint_pos_rad, dtype=np.float32)
        self.depth = DepthInput(m.depth) if m.depth is not None else None
        self.reset()

    @property
    def needs_depth(self) -> bool:
        """Whether the next :meth:`step` consumes a depth frame."""
        return self.depth is not None and self.depth.due(self.k)

    def reset(self) -> None:
        """Start again at step 0: zero last action, history and GRU state; the next step needs a frame."""
        m = self.meta
        self.k = 0
        self.last_action = np.zeros(len(m.joint_names), dtype=np.float32)
        self.history = np.zeros((1, max(m.history_length, 1), m.obs_size), dtype=np.float32)
        self.hidden = np.zeros(m.hidden_state_shape, dtype=np.float32) if m.hidden_state_shape else None
        if m.depth is not None:
            self.depth = DepthInput(m.depth)
        self.inputs: dict[str, np.ndarray] = {}
        """The graph's inputs at the last step (tests and logs read them)."""

    def observation(self, state: RobotState) -> np.ndarray:
        """[29] o_t of the current step (``policy.json`` observation.terms)."""
        m, s = self.meta, self._scales
        phase = math.fmod(self.k * m.control_dt_s / m.gait_period_s, 1.0)
        parts = [
            np.asarray(state.gyro_rad_s, dtype=np.float32) * s["ang_vel"],
            projected_gravity(state.imu_quat_wxyz),
            (np.asarray(state.joint_pos_rad, dtype=np.float32) - self.default_q) * s["joint_pos"],
            np.asarray(state.joint_vel_rad_s, dtype=np.float32) * s["joint_vel"],
            self.last_action,
            np.asarray(state.command, dtype=np.float32) * np.asarray(m.command_scale, dtype=np.float32),
            np.array([math.sin(2 * math.pi * phase), math.cos(2 * math.pi * phase)], dtype=np.float32),
        ]
        return np.concatenate(parts).astype(np.float32)

    def step(
        self,
        state: RobotState,
        depth_m: np.ndarray | None = None,
        privileged: dict[str, np.ndarray] | None = None,
    ) -> np.ndarray:
        """[6] joint targets (rad) for one policy step.

        Args:
            state: What the robot measures now.
            depth_m: [H, W] z-depth (m, 0 = no return) on the policy's pinhole, captured now
                (:func:`vmts.deploy.depth.resample_depth` maps a sensor's frame); needed when
                :attr:`needs_depth`, ignored otherwise.
            privileged: A teacher's privileged terms by name (``meta.privileged_terms``), from a
                simulation (:func:`vmts.deploy.privileged.privileged_inputs`); ignored otherwise.

        Raises:
            ValueError: a non-finite state or action, a due depth frame missing or of another size,
                or a teacher's privileged term missing, of another size or not finite.
        """
        for name in ("joint_pos_rad", "joint_vel_rad_s", "imu_quat_wxyz", "gyro_rad_s", "command"):
            value = np.asarray(getattr(state, name), dtype=np.float64)
            if not np.isfinite(value).all():
                raise ConfigError(f"robot state {name} is not finite: {value.tolist()}")
        m = self.meta
        o = self.observation(state)
        feed: dict[str, np.ndarray] = {"obs": o[None]}
        if m.privileged_terms:
            feed["obs"] = np.concatenate([o, *self._privileged(privileged or {})])[None]
        if "proprio_history" in m.input_names:
            self.history = np.concatenate([self.history[:, 1:], o[None, None]], axis=1)
            feed["proprio_history"] = self.history
        if self.depth is not None:
            feed["depth"] = self.depth.update(self.k, depth_m)
        if self.hidden is not None:
            feed["h_in"] = self.hidden
        outputs: dict[str, Any] = dict(zip(self._outputs, self.session.run(None, feed), strict=True))
        raw = outputs["actions"][0]
        if not np.isfinite(raw).all():
            raise ConfigError(f"the policy's action is not finite at step {self.k}: {raw.tolist()}")
        action = np.clip(raw, -m.action_clip, m.action_clip).astype(np.float32)
        if self.hidden is not None:
            self.hidden = outputs["h_out"]
        self.inputs = feed
        self.last_action = action
        self.k += 1
        return self.default_q + m.action_scale * action

    def _privileged(self, given: dict[str, np.ndarray]) -> list[np.ndarray]:
        """A teacher's privileged terms in ``policy.json`` order, each checked."""
        out = []
        for term, size in self.meta.privileged_terms:
            if term not in given:
                raise ConfigError(f"privileged input {term!r} missing: this teacher reads {self.meta.privileged_terms}")
            value = np.asarray(given[term], dtype=np.float32).reshape(-1)
            if value.shape != (size,) or not np.isfinite(value).all():
                raise ConfigError(f"privileged input {term!r} must be {size} finite numbers, got {value.tolist()}")
            out.append(value)
        return out
