"""The velocity-tracking locomotion task as an rsl_rl ``VecEnv``.

The class only wires the pieces together: the physics backend (``vmts.sim``), the terrain
component, commands, gait clock, observation groups, reward terms, terminations, resets and
randomization, each defined and tested in its own module.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

import vmts.envs.observations as obs_lib
from vmts.envs.builders import make_backend, make_depth_camera, soft_joint_limits
from vmts.envs.commands import heading_yaw_rate, sample_commands
from vmts.envs.config import EnvCfg, validate_env_cfg
from vmts.envs.events import due, episode_log, push_velocities
from vmts.envs.feet import FeetStep, FeetTracker
from vmts.envs.gait import gait_phase, phase_observation
from vmts.envs.nan_guard import finite_rows, sanitized
from vmts.envs.randomization import sample_physics
from vmts.envs.reward_inputs import gather_reward_inputs
from vmts.envs.reward_terms import RewardSum
from vmts.envs.rng import RngStreams
from vmts.envs.spawn import spawn_lift
from vmts.envs.terminations import base_height_over_ground, termination_causes
from vmts.envs.terrain_levels import TerrainLevels
from vmts.errors import ConfigError
from vmts.robots.p1 import FOOT_NAMES, FOOT_RADIUS_M, P1
from vmts.rotations import quat_rotate_inverse, yaw_from_quat, yaw_quat
from vmts.sensors.height_map import grid_points, height_map_from_ground, scan_points_w
from vmts.sim import SimState, build_scene
from vmts.sim.scene import build_tile_models
from vmts.terrain import FlatTerrain, TileTerrain, make_terrain
from vmts.terrain.curriculum import credited_progress

_GRAVITY_W = torch.tensor([0.0, 0.0, -1.0])


class LocomotionEnv(TerrainLevels, VecEnv):  # ty: ignore[incompatible-mutable-override]
    # (the mixin names the env's own types of cfg and device, narrower than VecEnv's declarations)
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
        if isinstance(self.terrain, TileTerrain):
            self.sim.set_worlds(build_tile_models(self.terrain, cfg.robot, timestep_s=cfg.sim_dt_s))
        model = self.sim.model
        self.env_origins = self.terrain.env_origins(n, dev)
        self.default_joint_pos = torch.tensor(P1.default_joint_pos_rad, device=dev)
        self.soft_joint_limits = soft_joint_limits(model, dev)
        self.commands_scale = torch.tensor(cfg.obs_scales.commands, device=dev)
        self.obs_groups = obs_lib.default_groups(cfg.terrain_categories)
        self.observed_groups, self._computed_groups = obs_lib.observed_and_computed(
            tuple(self.obs_groups), cfg.depth_camera.enabled, observed_groups
        )
        self._flat_ground = isinstance(self.terrain, FlatTerrain)
        """The ground is the plane z = 0: the height scan under the robots is constant zeros."""
        self.height_points_b = grid_points(cfg.height_map, dev)
        self.height_map_obs = torch.zeros(n, self.height_points_b.shape[0], device=dev)
        """[N, P] the actor's height map m_t (with ``cfg.height_map``'s noise and shift)."""
        self.height_map_clean = torch.zeros_like(self.height_map_obs)
        """[N, P] the critic's: the true grid, no noise."""
        self.ground_heights = torch.zeros(n, self.height_points_b.shape[0], device=dev)
        """[N, P] ground height (m) under each height-map point, refreshed after physics and resets."""
        self.map_shift_b = torch.zeros(n, 2, device=dev)
        """[N, 2] offset (m, yaw frame) of each robot's actor grid, drawn at reset (``shift_m``)."""
        self.shifted_ground_heights = torch.zeros_like(self.ground_heights)
        """[N, P] ground height (m) under the shifted actor grid (read only when ``shift_m`` > 0)."""

        z = lambda *shape: torch.zeros(*shape, device=dev)  # noqa: E731
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.actions, self.last_actions = z(n, 6), z(n, 6)
        self.commands = z(n, 3)
        self.heading = z(n)
        self.path_progress_m, self.commanded_m = z(n), z(n)
        self.last_base_xy = z(n, 2)
        self.last_joint_vel = z(n, 6)
        self.last_lin_vel_xy, self.last_lin_acc_xy = z(n, 2), z(n, 2)
        self.feet = FeetTracker(n, dev)
        """Contact, air time and swing apex of the feet (``feet.clearance_m``: sole over the ground, m)."""
        self.privileged_params = z(n, 8)
        self.delay_substeps = torch.zeros(n, dtype=torch.long, device=dev)
        self.rewards = RewardSum(cfg.rewards, self.dt, n, dev)
        """The reward terms, their weights and their sums over the running episodes."""
        self.episode_start_xy = z(n, 2)
        self.extras: dict = {}

        self.camera = make_depth_camera(cfg.depth_camera, self.terrain, model, n, dev, self.rng.camera)
        self.proprio_history: torch.Tensor | None = None
        self.base_pos_w = torch.zeros(n, 3, device=dev)
        self._foot_sites = self.sim.site_ids(FOOT_NAMES)
        self._reset_envs(torch.arange(n, device=dev), curriculum=False)
        self._refresh_base_state(*self.sim.joint_state())
        self._update_heading_commands()
        self.phase_obs = phase_observation(self.gait_phase())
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
        hm_cfg, base_z = self.cfg.height_map, self.base_pos_w[:, 2]
        self.height_map_clean = height_map_from_ground(hm_cfg, base_z, self.ground_heights, noisy=False)
        if hm_cfg.noise_m > 0 or hm_cfg.shift_m > 0:
            ground = self.shifted_ground_heights if hm_cfg.shift_m > 0 else self.ground_heights
            self.height_map_obs = height_map_from_ground(hm_cfg, base_z, ground, self.rng.noise)
        else:
            self.height_map_obs = self.height_map_clean
        groups = {k: obs_lib.compute_group(self, self.obs_groups[k], self.rng.noise) for k in self._computed_groups}
        history = self.proprio_history  # kept beside the camera (the students' and PIE's groups)
        if self.camera is not None and history is not None:
            if update_history:
                history = self.proprio_history = torch.cat([history[:, 1:], groups["policy"][:, None]], dim=1)
            elif self._history_fresh.any():  # reset outside a step: its first o_t, as a reset in a step gets
                history[self._history_fresh, -1] = groups["policy"][self._history_fresh]
            self._history_fresh[:] = False
            # top-level groups (rsl_rl's models read top-level groups): [N, F, H, W] and [N, L, D]
            if "depth" in self.observed_groups:
                groups["depth"] = self.camera.observation()
            if "proprio_history" in self.observed_groups:
                groups["proprio_history"] = history.clone()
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
            state = sanitized(state, invalid, last_qpos, last_qvel)
        self._refresh_base_state(state.qpos, state.qvel)
        yaw = yaw_from_quat(self.base_quat)
        self.path_progress_m += credited_progress(
            self.base_pos_w[:, :2] - self.last_base_xy, yaw, self.commands[:, :2], self.dt
        )
        self.commanded_m += torch.linalg.norm(self.commands[:, :2], dim=1) * self.dt
        inputs = gather_reward_inputs(self, state, *self._advance_trackers(state))
        causes = termination_causes(
            self.cfg.termination, state.link_contact_force, self.projected_gravity_b, self.base_height
        )
        terminated = torch.stack(list(causes.values())).any(dim=0)
        time_outs = self.episode_length_buf >= self.max_episode_length
        inputs.terminated = terminated
        rewards = self.rewards(inputs)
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
        self.phase_obs = phase_observation(self.gait_phase())
        self.last_joint_vel = self.joint_vel.clone()
        if self.camera is not None:  # just-reset envs were captured by the reset
            count = torch.where(dones, -1, self.episode_length_buf)
            legs = (state.leg_pos_w, state.leg_axis_w)  # reset envs are not refreshed here
            self.camera.step(count, self.terrain.mesh_index(), self.base_pos_w, self.base_quat, legs)
        obs = self._observe(update_history=True)
        bad_obs = ~finite_rows(obs)
        if bad_obs.any():  # observations of a finite state should be finite; reset what is not
            self._reset_void(bad_obs.nonzero(as_tuple=False).flatten())
            obs = self._observe(update_history=False)
            rewards = torch.where(bad_obs, 0.0, rewards)
            dones, invalid = dones | bad_obs, invalid | bad_obs
            self.extras["invalid"], self.extras["time_outs"] = invalid, self.extras["time_outs"] & ~bad_obs
        self.extras["log"]["Episode/nan_resets"] = invalid.sum()
        return obs, rewards, dones, self.extras

    # ------------------------------------------------------------------ state
    def gait_phase(self) -> torch.Tensor:
        """[N] each robot's gait phase in [0, 1): its episode time over ``cfg.gait_period_s``."""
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
        if self.cfg.height_map.shift_m > 0 and not self._flat_ground:
            self._scan_shifted_grid(ids)

    def _scan_shifted_grid(self, ids: torch.Tensor | None) -> None:
        """Ground heights under each robot's shifted actor grid (``HeightMapCfg.shift_m``)."""
        sel = slice(None) if ids is None else ids
        grid = self.height_points_b[None, :, :2] + self.map_shift_b[sel, None, :]
        pts = scan_points_w(self.base_pos_w[sel], self.base_quat[sel], grid)
        self.shifted_ground_heights[sel] = self.terrain.height(pts, ids)

    def _advance_trackers(self, state: SimState) -> tuple[torch.Tensor, FeetStep, torch.Tensor, torch.Tensor]:
        """Advance what the step keeps for the next: the feet tracker, the base's last velocity and acceleration.

        Returns the [N, 2] foot heights over the ground (m), the feet's step, and the [N, 2] base
        acceleration of this step and of the last one (m/s^2).
        """
        thr = self.cfg.rewards.contact_force_threshold_n
        foot_height = state.foot_pos_w[:, :, 2] - FOOT_RADIUS_M - self.terrain.height(state.foot_pos_w[:, :, :2])
        feet = self.feet.update(state.foot_force, foot_height, self.dt, thr)
        lin_vel_xy = self.base_lin_vel_b[:, :2]
        lin_acc_xy = (lin_vel_xy - self.last_lin_vel_xy) / self.dt
        last_lin_acc_xy = self.last_lin_acc_xy
        self.last_lin_vel_xy, self.last_lin_acc_xy = lin_vel_xy.clone(), lin_acc_xy
        return foot_height, feet, lin_acc_xy, last_lin_acc_xy

    # ------------------------------------------------------------------ resets and events
    def _log_episodes(self, ids: torch.Tensor) -> None:
        walked = torch.linalg.norm(self.base_pos_w[ids, :2] - self.episode_start_xy[ids], dim=1)
        causes = {cause: hit[ids] for cause, hit in self.extras["termination_causes"].items()}
        self.extras["log"].update(
            episode_log(
                self.rewards.names,
                self.rewards.episode_sums[:, ids],
                self.cfg.episode_length_s,
                walked,
                self.path_progress_m[ids],
                self.episode_length_buf[ids],
                self.dt,
                causes,
                self.extras["time_outs"][ids],
            )
        )
        self.rewards.episode_sums[:, ids] = 0.0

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
            params.explicit_pd.cpu().numpy() if self.cfg.randomization.explicit_pd_prob > 0 else None,
        )
        self.privileged_params[ids] = params.as_observation()
        self.delay_substeps[ids] = params.delay_substeps
        if self.cfg.height_map.shift_m > 0:
            shift = torch.rand(k, 2, generator=self.rng.noise, device=dev) * 2.0 - 1.0
            self.map_shift_b[ids] = shift * self.cfg.height_map.shift_m

        xy = self.env_origins[ids, :2] + c.xy_range_m * u(k, 2)
        z = c.base_height_m + self.terrain.height(xy, ids)
        quat = yaw_quat(torch.pi * u(k))
        joints = self.default_joint_pos + c.joint_pos_range_rad * u(k, 6)
        qpos = torch.cat([xy, z[:, None], quat, joints], dim=1)
        qpos[:, 2] += spawn_lift(self.sim, self.terrain, ids, qpos, self._foot_sites, c.spawn_clearance_m)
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
            self.last_lin_vel_xy,
            self.last_lin_acc_xy,
        ):
            buf[ids] = 0.0
        self.feet.reset(ids)

    def _reset_void(self, ids: torch.Tensor) -> None:
        """Reset envs whose step was void (non-finite numbers): no curriculum move, no episode log."""
        self.rewards.episode_sums[:, ids] = 0.0
        self._reset_envs(ids, curriculum=False)
        self._refresh_base_state(*self.sim.joint_state(), ids=ids)

    def _update_heading_commands(self) -> None:
        """With heading commands, the yaw-rate command follows the heading error (legged_gym)."""
        if self.cfg.commands.heading_command:
            yaw = yaw_from_quat(self.base_quat)
            self.commands[:, 2] = heading_yaw_rate(self.cfg.commands, self.heading, yaw)

    def _resample_and_push(self) -> None:
        ids = due(self.episode_length_buf, self.cfg.commands.resampling_time_s, self.dt)
        if len(ids) > 0:
            self.commands[ids], self.heading[ids] = sample_commands(
                self.cfg.commands, len(ids), self.rng.commands, self.device
            )
        r = self.cfg.randomization
        if r.enabled and r.push_interval_s > 0:
            ids = due(self.episode_length_buf, r.push_interval_s, self.dt)
            if len(ids) > 0:
                self.sim.add_base_velocity(ids, push_velocities(r, len(ids), self.rng.pushes, self.device))

    def close(self) -> None:
        """Release the physics threads."""
        self.sim.close()
