"""The velocity-tracking locomotion task as an rsl_rl ``VecEnv``.

The class only wires the pieces together: the physics backend (``vmts.sim``), the terrain
component, commands, gait clock, observation groups, reward terms, terminations, resets and
randomization, each defined and tested in its own module.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from vmts.envs import observations as obs_lib
from vmts.envs.commands import heading_yaw_rate, sample_commands
from vmts.envs.config import EnvCfg, validate_env_cfg
from vmts.envs.gait import gait_phase, gait_reference, phase_observation
from vmts.envs.math import quat_rotate_inverse, yaw_from_quat, yaw_quat
from vmts.envs.randomization import sample_physics
from vmts.envs.rewards import REWARD_TERMS, RewardInputs
from vmts.envs.rng import RngStreams
from vmts.errors import ConfigError
from vmts.robots.p1 import COLLISION_SENSORS as _LINKS
from vmts.robots.p1 import FOOT_NAMES, FOOT_RADIUS_M, LEG_CAPSULES, P1, TERMINATION_CONTACT_SENSORS
from vmts.sensors.depth_camera import DepthCamera, DepthCameraCfg, validate_depth_cfg
from vmts.sensors.height_map import grid_points, height_map_from_ground, scan_points_w
from vmts.sensors.raycaster import MeshRaycaster
from vmts.sim import MujocoCpuSim, PhysicsBackend, SimState, build_scene
from vmts.sim.scene import build_tile_models
from vmts.terrain import FlatTerrain, TileTerrain, make_terrain
from vmts.terrain.curriculum import credited_progress

_TERMINATION_LINKS = [_LINKS.index(n) for n in TERMINATION_CONTACT_SENSORS]
TERMINATION_CAUSES: tuple[str, ...] = ("base_contact", "abad_contact", "tilt", "low_base")
"""Why an episode ends early (``extras["termination_causes"]``); a fall may have several at once."""
_GRAVITY_W = torch.tensor([0.0, 0.0, -1.0])
_RING_ANGLES = torch.arange(16) * (2 * torch.pi / 16)
_FOOT_RING = torch.cat([torch.zeros(1, 2), torch.stack([torch.cos(_RING_ANGLES), torch.sin(_RING_ANGLES)], 1)])
"""[17, 2] the centre and 16 points of the unit circle: where the ground under a foot is sampled at spawn."""


def make_backend(cfg: EnvCfg, scene: mujoco.MjModel, device: torch.device) -> PhysicsBackend:
    """The physics backend ``cfg.sim.backend`` names, built over the compiled scene."""
    if cfg.sim.backend == "mujoco_warp":
        from vmts.sim.mujoco_warp import MujocoWarpSim

        s = cfg.sim
        return MujocoWarpSim(
            scene, cfg.num_envs, cfg.decimation, device, s.nconmax, s.njmax, cfg.robot, s.graph_capture
        )
    return MujocoCpuSim(scene, cfg.num_envs, cfg.decimation, cfg.nthread, device=device)


def make_depth_camera(
    cfg: DepthCameraCfg,
    terrain: FlatTerrain | TileTerrain,
    num_envs: int,
    device: torch.device,
    generator: torch.Generator,
    leg_shape: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> DepthCamera | None:
    """The student's depth camera over the terrain's meshes, or None when disabled."""
    if not cfg.enabled:
        return None
    validate_depth_cfg(cfg)
    raycaster = MeshRaycaster(terrain.meshes(), cfg.device or str(device))
    return DepthCamera(cfg, raycaster, num_envs, device, generator, leg_shape)


def base_height_over_ground(base_z_m: torch.Tensor, ground_m: torch.Tensor) -> torch.Tensor:
    """[N] base height (m) over the ground under the robot: base z minus the mean of the height scan.

    As legged_gym measures it: the mean of the ground under the height-map grid (11 x 11 points over
    +-0.5 m by default) moves smoothly as the robot crosses a stair edge, where the ground at the single
    point under the base jumps by a whole riser. Used by the reward, the terminations and the
    evaluation's height error alike.

    Args:
        base_z_m: [N] base heights (world, m).
        ground_m: [N, P] ground heights under the grid points (m).
    """
    return base_z_m - ground_m.mean(dim=1)


class LocomotionEnv(VecEnv):
    """N P1 robots tracking random velocity commands.

    Args:
        cfg: Task configuration (validated here).
        device: Torch device of all env tensors.
        observed_groups: The observation groups the env hands over (``get_observations``, ``step``);
            None: every group of ``obs_groups`` (plus ``depth`` and ``proprio_history`` with a
            camera). A trainer names just what its method reads, so no step computes, checks or
            stores a group nobody reads. The definitions of every group stay in ``obs_groups``.

    Raises:
        ConfigError: ``observed_groups`` names a group the env does not have.
    """

    def __init__(self, cfg: EnvCfg, device: str = "cpu", observed_groups: Sequence[str] | None = None) -> None:
        self.cfg = validate_env_cfg(cfg)
        self.device = torch.device(device)
        self.num_envs = cfg.num_envs
        self.num_actions = len(P1.joint_names)
        self.dt = cfg.policy_dt_s
        self.max_episode_length = int(round(cfg.episode_length_s / self.dt))
        self.rng = RngStreams.from_seed(cfg.seed, self.device)
        n, dev = self.num_envs, self.device

        self.terrain = make_terrain(cfg.terrain, n, dev, self.rng.curriculum)
        scene = build_scene(self.terrain, cfg.robot, timestep_s=cfg.sim_dt_s)
        self.sim = make_backend(cfg, scene, dev)
        self._has_tiles = isinstance(self.terrain, TileTerrain)
        if self._has_tiles:
            self.sim.set_worlds(build_tile_models(self.terrain, cfg.robot, timestep_s=cfg.sim_dt_s))
        model = self.sim.model
        self.env_origins = self.terrain.env_origins(n, dev)
        self.default_joint_pos = torch.tensor(P1.default_joint_pos_rad, device=dev)
        ranges = torch.tensor(model.jnt_range[1:], dtype=torch.float32, device=dev)
        mid, half = ranges.mean(dim=1), 0.5 * (ranges[:, 1] - ranges[:, 0])
        soft = 0.95  # legged_gym's soft_dof_pos_limit
        self.soft_joint_limits = torch.stack([mid - soft * half, mid + soft * half], dim=1)
        self.commands_scale = torch.tensor(cfg.obs_scales.commands, device=dev)
        self.reward_weights = cfg.rewards.resolved_weights()
        self.reward_scale = self.dt if cfg.rewards.scale_by_dt else 1.0
        self.obs_groups = obs_lib.default_groups(cfg.terrain_categories)
        camera_groups = ("depth", "proprio_history") if cfg.depth_camera.enabled else ()
        available = (*self.obs_groups, *camera_groups)
        observed = available if observed_groups is None else tuple(dict.fromkeys(observed_groups))
        unknown = [g for g in observed if g not in available]
        if unknown:
            raise ConfigError(f"observed_groups {unknown} are not observation groups of this env; expected {available}")
        self.observed_groups: tuple[str, ...] = observed
        """The groups of every observation the env hands over."""
        self._computed_groups = [g for g in self.obs_groups if g in observed or (g == "policy" and camera_groups)]
        self._flat_ground = isinstance(self.terrain, FlatTerrain)
        """The ground is the plane z = 0: the height scan under the robots is constant zeros."""
        self.height_points_b = grid_points(cfg.height_map, dev)
        self.height_map_obs = torch.zeros(n, self.height_points_b.shape[0], device=dev)
        self.ground_heights = torch.zeros(n, self.height_points_b.shape[0], device=dev)
        """[N, P] ground height (m) under each height-map point, refreshed after physics and resets."""

        z = lambda *shape: torch.zeros(*shape, device=dev)  # noqa: E731
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.actions, self.last_actions = z(n, 6), z(n, 6)
        self.commands = z(n, 3)
        self.heading = z(n)
        self.path_progress_m, self.commanded_m = z(n), z(n)
        self.last_base_xy = z(n, 2)
        self.last_joint_vel = z(n, 6)
        self.last_lin_vel_xy, self.last_lin_acc_xy = z(n, 2), z(n, 2)
        self.air_time, self.swing_height = z(n, 2), z(n, 2)
        self.last_air_time, self.last_swing_height = z(n, 2), z(n, 2)
        self.last_contact = torch.zeros(n, 2, dtype=torch.bool, device=dev)
        self.foot_contact = torch.zeros(n, 2, dtype=torch.bool, device=dev)
        self.foot_clearance_m = torch.zeros(n, 2, device=dev)
        """[N, 2] height (m) of each foot's sole above the ground under it, as of the last physics step."""
        self.privileged_params = z(n, 8)
        self.delay_substeps = torch.zeros(n, dtype=torch.long, device=dev)
        self.reward_names = tuple(self.reward_weights)
        self._reward_fns = [REWARD_TERMS[name] for name in self.reward_names]
        self._reward_coefs = torch.tensor(
            [w * self.reward_scale for w in self.reward_weights.values()], device=dev
        )  # [T] weight x dt of each term
        self.episode_sums = z(len(self.reward_names), n)
        """[T, N] each reward term's weighted sum over the running episode, in ``reward_names`` order."""
        self.episode_start_xy = z(n, 2)
        self.extras: dict = {}

        legs = [model.geom(g).id for g in LEG_CAPSULES]
        leg_shape = (
            torch.tensor(model.geom_size[legs, 1], dtype=torch.float32, device=dev),
            torch.tensor(model.geom_size[legs, 0], dtype=torch.float32, device=dev),
        )
        self.camera = make_depth_camera(cfg.depth_camera, self.terrain, n, dev, self.rng.camera, leg_shape)
        self.proprio_history: torch.Tensor | None = None
        self.base_pos_w = torch.zeros(n, 3, device=dev)
        self._foot_sites = self.sim.site_ids(FOOT_NAMES)
        self._reset_envs(torch.arange(n, device=dev), curriculum=False)
        self._refresh_base_state(*self.sim.joint_state())
        self._update_heading_commands()
        self.phase_obs = phase_observation(self._phase())
        if self.camera is not None:  # [N, L, D]: D measured on the policy group, not kept by hand
            probe = torch.Generator(device=dev)  # not rng.noise: the camera must not shift the noise draws
            width = obs_lib.compute_group(self, self.obs_groups["policy"], probe).shape[1]
            self.proprio_history = z(n, cfg.depth_camera.history_length, width)
            self._history_fresh = torch.ones(n, dtype=torch.bool, device=dev)
            """[N] robots reset outside a step, whose history still lacks their first o_t."""

    # ------------------------------------------------------------------ VecEnv API
    def get_observations(self) -> TensorDict:
        """Observation groups of the current state.

        A robot reset since the last step (at construction, or placed on a level) gets its current
        o_t in the last entry of its zeroed proprioceptive history, as a reset inside :meth:`step`
        does: the history at an episode's first step is always [0, ..., 0, o_0].
        """
        return self._observe(update_history=False)

    def _observe(self, update_history: bool) -> TensorDict:
        self.height_map_obs = height_map_from_ground(
            self.cfg.height_map, self.base_pos_w[:, 2], self.ground_heights, self.rng.noise
        )
        groups = {k: obs_lib.compute_group(self, self.obs_groups[k], self.rng.noise) for k in self._computed_groups}
        if self.camera is not None:
            if update_history:
                self.proprio_history = torch.cat([self.proprio_history[:, 1:], groups["policy"][:, None]], dim=1)
            elif self._history_fresh.any():  # reset outside a step: its first o_t, as a reset in a step gets
                self.proprio_history[self._history_fresh, -1] = groups["policy"][self._history_fresh]
            self._history_fresh[:] = False
            # top-level groups (rsl_rl's models read top-level groups): [N, F, H, W] and [N, L, D]
            if "depth" in self.observed_groups:
                groups["depth"] = self.camera.observation()
            if "proprio_history" in self.observed_groups:
                groups["proprio_history"] = self.proprio_history.clone()
        observed = {k: groups[k] for k in self.observed_groups}
        return TensorDict(observed, batch_size=[self.num_envs], device=self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Apply [N, 6] actions for one policy step (4 physics steps of 5 ms).

        NaN guard: an env whose action, physics state, reward or observation is not finite (or
        whose physics MuJoCo had to reset) is reset; its transition gets reward 0 and ``done``,
        is flagged in ``extras["invalid"]`` (the trainer masks it out of the update) and counted
        in ``extras["log"]["Episode/nan_resets"]``. A non-finite action is not applied (zeros).
        """
        if actions.shape != (self.num_envs, self.num_actions):
            raise ConfigError(
                f"actions must have shape {(self.num_envs, self.num_actions)}, got {tuple(actions.shape)}"
            )
        actions = actions.to(self.device)
        invalid = ~torch.isfinite(actions).all(dim=1)
        self.last_actions = self.actions
        self.actions = torch.clamp(torch.where(invalid[:, None], 0.0, actions), -100.0, 100.0)
        targets = self.default_joint_pos + P1.action_scale * self.actions
        last_qpos, last_qvel = self.qpos, self.qvel
        state = self.sim.step(targets, self.delay_substeps)
        self.episode_length_buf += 1

        if state.diverged is not None:  # the backend checked its whole state (non-finite, or reset by MuJoCo)
            invalid |= state.diverged
        else:
            invalid |= ~(torch.isfinite(state.qpos).all(dim=1) & torch.isfinite(state.qvel).all(dim=1))
        if invalid.any():  # keep the void envs' numbers finite until they are reset below
            state = _sanitized(state, invalid, last_qpos, last_qvel)
        self._refresh_base_state(state.qpos, state.qvel)
        yaw = yaw_from_quat(self.base_quat)
        self.path_progress_m += credited_progress(
            self.base_pos_w[:, :2] - self.last_base_xy, yaw, self.commands[:, :2], self.dt
        )
        self.commanded_m += torch.linalg.norm(self.commands[:, :2], dim=1) * self.dt
        inputs = self._reward_inputs(state)
        causes = self._termination_causes(state)
        terminated = torch.stack(list(causes.values())).any(dim=0)
        time_outs = self.episode_length_buf >= self.max_episode_length
        inputs.terminated = terminated
        rewards = self._rewards(inputs)
        invalid |= ~torch.isfinite(rewards)

        dones = terminated | time_outs | invalid
        time_outs = time_outs & ~invalid
        self.extras = {"time_outs": time_outs, "invalid": invalid, "termination_causes": causes, "log": {}}
        done_ids = (dones & ~invalid).nonzero(as_tuple=False).flatten()
        if len(done_ids) > 0:
            self._log_episodes(done_ids)
            self._reset_envs(done_ids)
            self._refresh_base_state(*self.sim.joint_state(), ids=done_ids)
        if invalid.any():
            self._reset_void(invalid.nonzero(as_tuple=False).flatten())
        rewards = torch.where(invalid, 0.0, rewards)
        for key, value in self.terrain.level_stats().items():
            self.extras["log"][f"Curriculum/{key}"] = value
        self.last_base_xy = self.base_pos_w[:, :2].clone()
        self._resample_and_push()
        self._update_heading_commands()
        self.phase_obs = phase_observation(self._phase())
        self.last_joint_vel = self.joint_vel.clone()
        if self.camera is not None:  # just-reset envs were captured by the reset
            count = torch.where(dones, -1, self.episode_length_buf)
            legs = (state.leg_pos_w, state.leg_axis_w)  # reset envs are not refreshed here
            self.camera.step(count, self.terrain.mesh_index(), self.base_pos_w, self.base_quat, legs)
        obs = self._observe(update_history=True)
        bad_obs = ~_finite_rows(obs)
        if bad_obs.any():  # observations of a finite state should be finite; reset what is not
            self._reset_void(bad_obs.nonzero(as_tuple=False).flatten())
            obs = self._observe(update_history=False)
            rewards = torch.where(bad_obs, 0.0, rewards)
            dones, invalid = dones | bad_obs, invalid | bad_obs
            self.extras["invalid"], self.extras["time_outs"] = invalid, self.extras["time_outs"] & ~bad_obs
        self.extras["log"]["Episode/nan_resets"] = invalid.sum()
        return obs, rewards, dones, self.extras

    # ------------------------------------------------------------------ state
    def _phase(self) -> torch.Tensor:
        return gait_phase(self.episode_length_buf.float() * self.dt, self.cfg.gait_period_s)

    def _refresh_base_state(self, qpos: torch.Tensor, qvel: torch.Tensor, ids: torch.Tensor | None = None) -> None:
        """Derive the base quantities every observation and reward reads from [N, 13] qpos, [N, 12] qvel.

        The ground under the height-map grid is re-scanned for envs ``ids`` only (default all): after
        resets, only the reset robots moved. Flat ground is never scanned: its heights are zeros.
        """
        self.qpos, self.qvel = qpos, qvel
        self.base_pos_w, self.base_quat = qpos[:, :3], qpos[:, 3:7]
        self.base_lin_vel_b = quat_rotate_inverse(self.base_quat, qvel[:, :3])
        self.base_ang_vel_b = qvel[:, 3:6]
        self.projected_gravity_b = quat_rotate_inverse(
            self.base_quat, _GRAVITY_W.to(self.device).expand(self.num_envs, 3)
        )
        self.joint_pos, self.joint_vel = qpos[:, 7:], qvel[:, 6:]
        if self._flat_ground:
            pass  # the plane z = 0 under every grid point: ground_heights stays the zeros it was made as
        elif ids is None:
            pts = scan_points_w(self.base_pos_w, self.base_quat, self.height_points_b)
            self.ground_heights = self.terrain.height(pts)
        else:
            pts = scan_points_w(self.base_pos_w[ids], self.base_quat[ids], self.height_points_b)
            self.ground_heights[ids] = self.terrain.height(pts, ids)
        self.base_height = base_height_over_ground(self.base_pos_w[:, 2], self.ground_heights)

    def _reward_inputs(self, state: SimState) -> RewardInputs:
        """Contact bookkeeping and everything the reward terms read."""
        thr = self.cfg.rewards.contact_force_threshold_n
        contact = state.foot_force > thr
        contact_filt = contact | self.last_contact
        self.last_contact = contact
        self.foot_contact = contact
        foot_height = state.foot_pos_w[:, :, 2] - FOOT_RADIUS_M - self.terrain.height(state.foot_pos_w[:, :, :2])
        self.foot_clearance_m = foot_height
        first_contact = (self.air_time > 0.0) & contact_filt
        self.air_time += self.dt
        self.swing_height = torch.maximum(self.swing_height, foot_height)
        air_time = self.air_time.clone()
        self.last_air_time = torch.where(first_contact, air_time, self.last_air_time)
        self.last_swing_height = torch.where(first_contact, self.swing_height, self.last_swing_height)
        self.air_time = self.air_time * (~contact_filt)
        self.swing_height = self.swing_height * (~contact_filt)

        stance_ref, swing_shape = gait_reference(self._phase())
        foot_rel_w = state.foot_pos_w - self.base_pos_w[:, None, :]
        quat2 = self.base_quat[:, None, :].expand(-1, 2, -1)
        lin_vel_xy = self.base_lin_vel_b[:, :2]
        lin_acc_xy = (lin_vel_xy - self.last_lin_vel_xy) / self.dt
        inputs = RewardInputs(
            base_lin_vel_b=self.base_lin_vel_b,
            base_ang_vel_b=self.base_ang_vel_b,
            projected_gravity_b=self.projected_gravity_b,
            base_height_m=self.base_height,
            joint_pos_rad=self.joint_pos,
            joint_vel=self.joint_vel,
            joint_acc=(self.joint_vel - self.last_joint_vel) / self.dt,
            joint_torque=state.joint_torque,
            actions=self.actions,
            last_actions=self.last_actions,
            commands=self.commands,
            foot_pos_b=quat_rotate_inverse(quat2, foot_rel_w),
            foot_height_m=foot_height,
            foot_vel_w=state.foot_vel_w,
            foot_force=state.foot_force,
            foot_contact=contact,
            first_contact=first_contact,
            air_time_s=air_time,
            last_air_time_s=self.last_air_time,
            last_swing_height_m=self.last_swing_height,
            reference_stance=stance_ref,
            foot_height_target_m=self.cfg.rewards.params.feet_height_max_m * swing_shape,
            num_collisions=(state.link_contact_force > thr).sum(dim=1),
            base_lin_acc_xy=lin_acc_xy,
            last_base_lin_acc_xy=self.last_lin_acc_xy,
            terminated=torch.zeros(self.num_envs, dtype=torch.bool, device=self.device),
            joint_pos_limits=self.soft_joint_limits,
        )
        self.last_lin_vel_xy, self.last_lin_acc_xy = lin_vel_xy.clone(), lin_acc_xy
        return inputs

    def _termination_causes(self, state: SimState) -> dict[str, torch.Tensor]:
        """[N] bool per cause of ``TERMINATION_CAUSES``, of the state after this step's physics."""
        t = self.cfg.termination
        force = state.link_contact_force[:, _TERMINATION_LINKS]  # [N, 3]: base, abad L, abad R (N)
        return {
            "base_contact": force[:, 0] > t.contact_force_n,
            "abad_contact": (force[:, 1:] > t.contact_force_n).any(dim=1),
            "tilt": torch.acos(torch.clamp(-self.projected_gravity_b[:, 2], -1.0, 1.0)) > t.max_tilt_rad,
            # non-finite states never get here (the NaN guard in step)
            "low_base": self.base_height < t.min_base_height_m,
        }

    def _rewards(self, inputs: RewardInputs) -> torch.Tensor:
        """[N] the step's reward: every term x its weight x dt, summed (terms in ``reward_names`` order)."""
        params = self.cfg.rewards.params
        values = torch.stack([fn(inputs, params) for fn in self._reward_fns]) * self._reward_coefs[:, None]  # [T, N]
        self.episode_sums += values
        total = values[0].clone()
        for v in values[1:]:  # term by term, in order: the same float sums as adding each term as it comes
            total += v
        if self.cfg.rewards.only_positive:
            total = torch.clamp(total, min=0.0)
        return total

    # ------------------------------------------------------------------ resets and events
    def _log_episodes(self, ids: torch.Tensor) -> None:
        log = self.extras["log"]
        means = self.episode_sums[:, ids].mean(dim=1) / self.cfg.episode_length_s  # [T]
        for name, mean in zip(self.reward_names, means, strict=True):
            log[f"Episode_Reward/{name}"] = mean
        self.episode_sums[:, ids] = 0.0
        walked = torch.linalg.norm(self.base_pos_w[ids, :2] - self.episode_start_xy[ids], dim=1)
        log["Episode/distance_m"] = torch.mean(walked)
        log["Episode/progress_m"] = torch.mean(self.path_progress_m[ids])
        log["Episode/length_s"] = torch.mean(self.episode_length_buf[ids].float()) * self.dt
        for cause, hit in self.extras["termination_causes"].items():  # share of the episodes ended now
            log[f"Episode_Termination/{cause}"] = torch.mean(hit[ids].float())
        log["Episode_Termination/time_out"] = torch.mean(self.extras["time_outs"][ids].float())

    def _reset_envs(self, ids: torch.Tensor, curriculum: bool = True) -> None:
        """Move robots on the curriculum, randomize physics, pose and velocity, clear buffers."""
        k, dev, g, c = len(ids), self.device, self.rng.init_state, self.cfg.init_state
        if curriculum:
            walked = torch.linalg.norm(self.base_pos_w[ids, :2] - self.episode_start_xy[ids], dim=1)
            left_s = torch.clamp(self.max_episode_length - self.episode_length_buf[ids], min=0).float() * self.dt
            asked = self.commanded_m[ids] + torch.linalg.norm(self.commands[ids, :2], dim=1) * left_s
            self.terrain.reset(ids, walked, self.path_progress_m[ids], asked, self.extras["time_outs"][ids])
        self.assign_tiles(ids)

        def u(*shape: int) -> torch.Tensor:
            return torch.rand(*shape, generator=g, device=dev) * 2.0 - 1.0

        params = sample_physics(self.cfg.randomization, k, self.cfg.sim_dt_s, self.rng.physics, dev)
        self.sim.set_physical_params(
            ids.tolist(),
            params.payload_kg.cpu().numpy(),
            params.com_shift_m.cpu().numpy(),
            params.friction.cpu().numpy(),
            params.kp_factor.cpu().numpy(),
            params.kd_factor.cpu().numpy(),
        )
        self.privileged_params[ids] = params.as_observation()
        self.delay_substeps[ids] = params.delay_substeps

        xy = self.env_origins[ids, :2] + c.xy_range_m * u(k, 2)
        z = c.base_height_m + self.terrain.height(xy, ids)
        quat = yaw_quat(torch.pi * u(k))
        joints = self.default_joint_pos + c.joint_pos_range_rad * u(k, 6)
        qpos = torch.cat([xy, z[:, None], quat, joints], dim=1)
        qpos[:, 2] += self._spawn_lift(ids, qpos)
        qvel = torch.cat([c.base_vel_range * u(k, 6), torch.zeros(k, 6, device=dev)], dim=1)
        self.sim.set_root_and_joints(ids, qpos, qvel)
        if self.camera is not None:
            self.camera.reset(ids, self.terrain.mesh_index()[ids], qpos[:, :3], quat)
        if self.proprio_history is not None:
            self.proprio_history[ids] = 0.0
            self._history_fresh[ids] = True

        self.episode_length_buf[ids] = 0
        self.episode_start_xy[ids] = xy
        self.last_base_xy[ids] = xy
        self.path_progress_m[ids] = 0.0
        self.commanded_m[ids] = 0.0
        self.commands[ids], self.heading[ids] = sample_commands(self.cfg.commands, k, self.rng.commands, dev)
        for buf in (
            self.actions,
            self.last_actions,
            self.last_joint_vel,
            self.air_time,
            self.swing_height,
            self.last_air_time,
            self.last_swing_height,
            self.last_lin_vel_xy,
            self.last_lin_acc_xy,
        ):
            buf[ids] = 0.0
        self.last_contact[ids] = False
        self.foot_contact[ids] = False

    def _reset_void(self, ids: torch.Tensor) -> None:
        """Reset envs whose step was void (non-finite numbers): no curriculum move, no episode log."""
        self.episode_sums[:, ids] = 0.0
        self._reset_envs(ids, curriculum=False)
        self._refresh_base_state(*self.sim.joint_state(), ids=ids)

    def _spawn_lift(self, ids: torch.Tensor, qpos: torch.Tensor) -> torch.Tensor:
        """[K] height (m) to raise spawning robots by so that no foot starts inside the ground.

        The feet are placed by forward kinematics of the sampled pose. A foot sphere is clear of the
        ground when its lowest point is above the highest ground within its radius (on a slope the
        sphere touches beside the point under its centre), so the ground is sampled at the centre
        and on the circle of the foot's radius, and a foot below it lifts its robot by the
        difference plus ``spawn_clearance_m``.
        """
        feet = self.sim.site_positions(ids, qpos, self._foot_sites)  # [K, 2, 3]
        ring = _FOOT_RING.to(feet.device) * FOOT_RADIUS_M  # [R, 2]
        pts = feet[:, :, None, :2] + ring  # [K, 2, R, 2]
        ground = self.terrain.height(pts.reshape(len(ids), -1, 2), ids).reshape(pts.shape[:-1]).max(dim=2).values
        depth = ground + FOOT_RADIUS_M + self.cfg.init_state.spawn_clearance_m - feet[:, :, 2]
        return torch.clamp(depth.max(dim=1).values, min=0.0)

    def _update_heading_commands(self) -> None:
        """With heading commands, the yaw-rate command follows the heading error (legged_gym)."""
        if self.cfg.commands.heading_command:
            yaw = yaw_from_quat(self.base_quat)
            self.commands[:, 2] = heading_yaw_rate(self.cfg.commands, self.heading, yaw)

    def place_on_level(self, level: int) -> None:
        """Move every robot to ``level`` of its terrain column and reset it there (evaluation, videos).

        Raises:
            ValueError: the terrain has no levels, or ``level`` is outside them.
        """
        levels = getattr(self.terrain, "levels", None)
        if levels is None or not 0 <= level < self.cfg.terrain.num_levels:
            raise ConfigError(f"level {level} must be in [0, {self.cfg.terrain.num_levels}) of a curriculum terrain")
        self.set_terrain_levels(torch.full_like(levels, level))

    def set_terrain_levels(self, levels: torch.Tensor, columns: torch.Tensor | None = None) -> None:
        """Put every robot on [N] given levels (and columns) of the grid and reset it there.

        Args:
            levels: [N] row of each robot (resumed runs, evaluation).
            columns: [N] column (terrain type) of each robot; None keeps the columns.

        Raises:
            ValueError: the terrain has no levels, or ``levels``/``columns`` has another shape or leaves the grid.
        """
        own = getattr(self.terrain, "levels", None)
        if own is None or levels.shape != own.shape or (columns is not None and columns.shape != own.shape):
            shapes = tuple(levels.shape) if columns is None else (tuple(levels.shape), tuple(columns.shape))
            raise ConfigError(
                f"terrain levels/columns of shape {shapes} do not fit this env "
                f"({'no curriculum' if own is None else tuple(own.shape)})"
            )
        tc = self.cfg.terrain
        for name, v, hi in (("levels", levels, tc.num_levels), ("columns", columns, tc.num_cols)):
            if v is not None and v.numel() and not (int(v.min()) >= 0 and int(v.max()) < hi):
                raise ConfigError(f"terrain {name} must be in [0, {hi}), got {v.tolist()}")
        own[:] = levels.to(own.device)
        if columns is not None:
            self.terrain.cols[:] = columns.to(own.device)
        self._reset_envs(torch.arange(self.num_envs, device=self.device), curriculum=False)
        self._refresh_base_state(*self.sim.joint_state())
        self._update_heading_commands()

    def assign_tiles(self, ids: torch.Tensor) -> None:
        """Put envs into the MuJoCo worlds of their (possibly new, after the curriculum) tiles."""
        if self._has_tiles:
            self.sim.set_world(ids.tolist(), self.terrain.tile_ids[ids].tolist())

    def _resample_and_push(self) -> None:
        steps = self.episode_length_buf
        every = max(1, int(round(self.cfg.commands.resampling_time_s / self.dt)))
        ids = ((steps % every == 0) & (steps > 0)).nonzero(as_tuple=False).flatten()
        if len(ids) > 0:
            self.commands[ids], self.heading[ids] = sample_commands(
                self.cfg.commands, len(ids), self.rng.commands, self.device
            )
        r = self.cfg.randomization
        if r.enabled and r.push_interval_s > 0:
            every = max(1, int(round(r.push_interval_s / self.dt)))
            ids = ((steps % every == 0) & (steps > 0)).nonzero(as_tuple=False).flatten()
            if len(ids) > 0:
                dv = torch.rand(len(ids), 2, generator=self.rng.pushes, device=self.device) * 2 - 1
                dv = torch.cat([dv * r.push_vel_xy_m_s, torch.zeros(len(ids), 1, device=self.device)], dim=1)
                self.sim.add_base_velocity(ids, dv)

    def close(self) -> None:
        """Release the physics threads."""
        self.sim.close()


def _sanitized(state: SimState, invalid: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> SimState:
    """``state`` with the rows of the ``invalid`` envs made finite.

    Their qpos and qvel become [N, nq] ``qpos`` and [N, nv] ``qvel`` of before the step, and
    non-finite sensor values 0 (those envs are reset before anyone reads them).
    """
    rows = invalid[:, None]
    fields = {}
    for f in dataclasses.fields(state):
        v = getattr(state, f.name)
        if f.name == "qpos":
            v = torch.where(rows, qpos, v)
        elif f.name == "qvel":
            v = torch.where(rows, qvel, v)
        elif v is not None and v.is_floating_point():
            v = torch.where(invalid.view(-1, *([1] * (v.dim() - 1))), torch.nan_to_num(v, 0.0, 0.0, 0.0), v)
        fields[f.name] = v
    return SimState(**fields)


def _finite_rows(obs: TensorDict) -> torch.Tensor:
    """[N] bool: every observation value of the env is finite.

    First one sum over every value: a NaN or an infinity anywhere makes it non-finite, so a finite
    sum clears every row at once (the usual case); only a non-finite one (or an overflow of huge
    finite values) looks at each row.
    """
    leaves = list(obs.values(include_nested=True, leaves_only=True))
    if torch.isfinite(torch.stack([v.sum() for v in leaves]).sum()):
        return torch.ones(obs.batch_size[0], dtype=torch.bool, device=obs.device)
    ok = torch.ones(obs.batch_size[0], dtype=torch.bool, device=obs.device)
    for v in leaves:
        ok &= torch.isfinite(v.reshape(v.shape[0], -1)).all(dim=1)
    return ok
