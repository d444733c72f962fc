"""Batched MuJoCo Warp physics: every robot a world of one ``mujoco_warp`` model/data, on a GPU or Warp's CPU.

The same MJCF and solver family as MuJoCo C (``vmts.sim.mujoco_cpu``), built for thousands of
worlds on an NVIDIA GPU. One ``mjw.Model`` holds the scene; the fields that domain randomization
changes per robot (base mass and centre of mass, geom friction, actuator gains) get a leading
dimension of ``num_envs`` (``put_model(..., batch_sizes)``), so each world is simulated with its
own draw. State and sensors are read through zero-copy torch views of the Warp arrays
(``wp.to_torch``) and handed to the env as the same :class:`SimState` as the CPU backend's.

Differences from the CPU backend, by design of the engine:

- single precision (MuJoCo C runs in double): trajectories agree with MuJoCo C to the tolerance
  ``tests/test_sim_warp.py`` states, not to the bit;
- an unstable world is not reset by the engine (MuJoCo C resets it with a warning): a world
  whose state is not finite or beyond ``DIVERGED_VEL`` is reported in ``SimState.diverged``, and
  the env resets it, as on the CPU;
- one model cannot hold a different tile per world the way one ``MjModel`` per robot can: the
  curriculum's tiles become per-world placements of fixed terrain slots (``vmts.sim.warp_terrain``).

Neither backend recomputes the model's derived constants (``mj_setConst``) after a mass change, so
both simulate the same draw the same way.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import mujoco
import numpy as np
import torch

from vmts.errors import ConfigError
from vmts.robots.p1 import COLLISION_SENSORS, FOOT_NAMES, LEG_CAPSULES
from vmts.sim.model_info import sensor_slice
from vmts.sim.state import SimState

DIVERGED_VEL = 1e4
"""A world whose |qvel| exceeds this (m/s or rad/s) has blown up (MuJoCo C's own limit is 1e10 on qacc)."""

BATCHED_FIELDS = ("body_mass", "body_ipos", "geom_friction", "actuator_gainprm", "actuator_biasprm")
"""Model fields with one value per world: what domain randomization draws per robot."""


def _import_warp():  # the modules
    """``warp`` and ``mujoco_warp``, initialized quietly; a clear error where they are missing."""
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ConfigError(
            f"the mujoco_warp backend needs the mujoco-warp package ({exc}); "
            "pip install mujoco-warp==4.0.0, or use --env.sim.backend mujoco_cpu"
        ) from exc
    from vmts.warp_runtime import init_warp

    init_warp()
    return wp, mjw


class MujocoWarpSim:
    """``num_envs`` worlds of one MuJoCo Warp model, stepped ``decimation`` times per policy step.

    Args:
        model: Compiled scene (robot + flat ground).
        num_envs: Number of worlds (robots).
        decimation: Physics steps per policy step.
        device: Torch device of the state tensors; the Warp device is the same ("cpu" or "cuda[:i]").
        nconmax: Contacts per world the engine reserves room for.
        njmax: Constraint rows per world the engine reserves room for.
        robot: The robot's name (``set_worlds`` rebuilds the model around it with terrain slots).
        graph_capture: Capture one physics step in a Warp graph at the first step and replay it (a
            CUDA graph on a GPU: one launch instead of the engine's hundreds of kernel launches; Warp
            captures on its CPU device too, which removes the launches' Python overhead); a capture
            that fails warns and falls back to launching the kernels.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        decimation: int,
        device: str | torch.device = "cpu",
        nconmax: int = 32,
        njmax: int = 128,
        robot: str = "p1",
        graph_capture: bool = True,
    ) -> None:
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        if decimation < 1:
            raise ConfigError(f"decimation must be >= 1, got {decimation}")
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        self.num_envs = num_envs
        self.decimation = decimation
        self.device = torch.device(device)
        self.robot = robot
        self._nconmax, self._njmax = nconmax, njmax
        self._wp_device = "cpu" if self.device.type == "cpu" else f"cuda:{self.device.index or 0}"
        self.graph_capture = graph_capture
        """Whether the physics step runs as a captured graph (False when off, or after a failed capture)."""
        self._graph = None  # the captured step of the current model/data (``_build`` drops it)
        n, dev = num_envs, self.device
        self._last_ctrl = torch.zeros(n, model.nu, device=dev)
        self._foot_force = torch.zeros(n, len(FOOT_NAMES), device=dev)
        self._link_force = torch.zeros(n, len(COLLISION_SENSORS), device=dev)
        self._params = {
            "payload_kg": np.zeros(n),
            "com_shift_m": np.zeros((n, 3)),
            "friction": float(model.geom_friction[:, 0].max()) * np.ones(n),
            "kp_factor": np.ones(n),
            "kd_factor": np.ones(n),
        }
        self._terrain: dict[str, torch.Tensor] = {}  # per-tile values of the terrain fields (set_worlds)
        self._build(model, BATCHED_FIELDS)

    def _scope(self):  # a Warp context manager
        """Where Warp runs: the CPU device, or torch's current CUDA stream.

        On one stream, torch's writes into the shared arrays (controls, resets) and the engine's
        kernels run in program order.
        """
        if self._wp_device == "cpu":
            return self._wp.ScopedDevice("cpu")
        return self._wp.ScopedStream(self._wp.stream_from_torch(torch.cuda.current_stream(self.device)))

    def _build(self, model: mujoco.MjModel, fields: Sequence[str]) -> None:
        """(Re)create the Warp model and data of ``model`` with ``fields`` per world; state at the defaults."""
        wp, mjw = self._wp, self._mjw
        self.model = model
        self._graph = None
        with self._scope():
            self._m = mjw.put_model(model, batch_sizes=dict.fromkeys(fields, self.num_envs))
            self._d = mjw.make_data(model, nworld=self.num_envs, nconmax=self._nconmax, njmax=self._njmax)
        # In single precision the line search often ends at its iteration cap (the step still
        # converges: the test's trajectories match MuJoCo C's); the engine would print that each step.
        self._m.opt.warn_overflow &= ~int(mjw.OverflowType.LS_ITERATIONS)
        t = wp.to_torch
        self.qpos, self.qvel, self.ctrl = t(self._d.qpos), t(self._d.qvel), t(self._d.ctrl)
        self.sensordata = t(self._d.sensordata)
        self._fields = {name: t(getattr(self._m, name)) for name in fields}
        self._nominal = {name: v[0].clone() for name, v in self._fields.items()}
        self._scratch = mujoco.MjData(model)
        sens = {model.sensor(i).name: sensor_slice(model, i) for i in range(model.nsensor)}
        self._sens = sens
        self._foot_force_idx = [sens[f"{f}_force"].start for f in FOOT_NAMES]
        self._link_idx = [sens[s].start for s in COLLISION_SENSORS]
        self._tau_idx = [sens[f"tau_{model.joint(model.actuator_trnid[a, 0]).name}"].start for a in range(model.nu)]
        p = self._params
        self.set_physical_params(
            range(self.num_envs), p["payload_kg"], p["com_shift_m"], p["friction"], p["kp_factor"], p["kd_factor"]
        )

    # ------------------------------------------------------------------ stepping
    def step(self, joint_targets: torch.Tensor, delay_substeps: torch.Tensor | None = None) -> SimState:
        """Advance every world by one policy step; [N, 6] PD targets (rad), [N] substeps of latency."""
        new = joint_targets.detach().to(self.device, torch.float32)
        old = self._last_ctrl
        self._foot_force.zero_()
        self._link_force.zero_()
        for k in range(self.decimation):
            if delay_substeps is None:
                self.ctrl.copy_(new)
            else:
                use_old = (delay_substeps.to(self.device) > k)[:, None]
                self.ctrl.copy_(torch.where(use_old, old, new))
            self._physics_step()
            s = self.sensordata
            torch.maximum(self._foot_force, s[:, self._foot_force_idx], out=self._foot_force)
            torch.maximum(self._link_force, s[:, self._link_idx], out=self._link_force)
        self._last_ctrl = new.clone()
        state = self.state()
        finite = torch.isfinite(self.qpos).all(dim=1) & torch.isfinite(self.qvel).all(dim=1)
        finite &= torch.isfinite(self.sensordata).all(dim=1)
        state.diverged = ~finite | (self.qvel.abs().amax(dim=1) > DIVERGED_VEL)
        return state

    def _physics_step(self) -> None:
        """One ``mjw.step`` of every world: a replay of the captured graph where there is one."""
        if self.graph_capture and self._graph is None:
            self._graph = self._capture()
        with self._scope():
            if self._graph is not None:
                self._wp.capture_launch(self._graph)  # CUDA: on torch's stream, after its writes of the controls
            else:
                self._mjw.step(self._m, self._d)

    def _capture(self):  # a Warp graph
        """Capture one ``mjw.step`` of the current model/data in a graph (None, warned, where it fails).

        The capture records the kernels and runs nothing. On CUDA it is made on Warp's own stream of
        the device (CUDA cannot capture torch's legacy default stream) and replayed on torch's
        current stream, so the replay stays ordered with torch's writes and reads of the shared arrays.
        The graph reads the model and data arrays in place: per-world parameters, resets and
        controls written into them between replays are seen; a rebuilt model (``set_worlds``) is
        captured again. A change of a host-side setting of the model (``opt`` fields) or a rebound
        array would need a new capture too (set ``self._graph = None``); nothing here does either.
        The kernels ``mjw.step`` builds per call are compiled during the capture (Warp's default),
        not every module of the process ahead of it.
        """
        wp = self._wp
        try:
            with wp.ScopedDevice(self._wp_device), wp.ScopedCapture() as capture:
                self._mjw.step(self._m, self._d)
        except Exception as exc:  # any failure of the capture falls back to plain launches
            warnings.warn(
                f"capturing mjw.step in a graph failed on {self._wp_device} ({type(exc).__name__}: {exc}); "
                "stepping without a graph (slower, same physics)",
                RuntimeWarning,
                stacklevel=3,
            )
            self.graph_capture = False
            return None
        return capture.graph

    def state(self) -> SimState:
        """The current state (sensors of the last substep; zeros before the first step)."""
        s, idx = self.sensordata, self._sens

        def stack(names: Sequence[str], suffix: str) -> torch.Tensor:
            return torch.stack([s[:, idx[f"{n}{suffix}"]] for n in names], dim=1).clone()

        return SimState(
            qpos=self.qpos.clone(),
            qvel=self.qvel.clone(),
            base_lin_vel_b=s[:, idx["base_lin_vel"]].clone(),
            base_ang_vel_b=s[:, idx["base_ang_vel"]].clone(),
            foot_pos_w=stack(FOOT_NAMES, "_pos"),
            foot_vel_w=stack(FOOT_NAMES, "_vel"),
            foot_force=self._foot_force.clone(),
            link_contact_force=self._link_force.clone(),
            joint_torque=s[:, self._tau_idx].clone(),
            leg_pos_w=stack(LEG_CAPSULES, "_pos"),
            leg_axis_w=stack(LEG_CAPSULES, "_axis"),
        )

    def joint_state(self) -> tuple[torch.Tensor, torch.Tensor]:
        """[N, nq] qpos and [N, nv] qvel."""
        return self.qpos.clone(), self.qvel.clone()

    # ------------------------------------------------------------------ resets
    def set_root_and_joints(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Reset worlds to a state: the engine's defaults (warm starts, contacts), then [K, nq] qpos, [K, nv] qvel."""
        ids = env_ids.to(self.device, torch.long)
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        mask[ids] = True
        with self._scope():
            self._mjw.reset_data(self._m, self._d, reset=self._wp.from_torch(mask))
        self.qpos[ids] = qpos.to(self.device, torch.float32)
        self.qvel[ids] = qvel.to(self.device, torch.float32)
        self.ctrl[ids] = 0.0
        self._last_ctrl[ids] = 0.0
        self.sensordata[ids] = 0.0
        self._foot_force[ids] = 0.0
        self._link_force[ids] = 0.0

    def add_base_velocity(self, env_ids: torch.Tensor, dv_w: torch.Tensor) -> None:
        """Add [K, 3] world-frame linear velocity (m/s) to bases (pushes)."""
        ids = env_ids.to(self.device, torch.long)
        self.qvel[ids, :3] += dv_w.to(self.device, torch.float32)

    def site_ids(self, names: Sequence[str]) -> list[int]:
        """Ids of named sites."""
        return [self.model.site(name).id for name in names]

    def site_positions(self, env_ids: torch.Tensor, qpos: torch.Tensor, sites: Sequence[int]) -> torch.Tensor:
        """[K, S, 3] world positions of sites of worlds posed at [K, nq] ``qpos`` (host kinematics, state unchanged)."""
        q = qpos.detach().to("cpu", torch.float64).numpy()
        out = np.zeros((len(q), len(sites), 3))
        for k in range(len(q)):
            self._scratch.qpos[:] = q[k]
            mujoco.mj_kinematics(self.model, self._scratch)
            out[k] = self._scratch.site_xpos[sites]
        return torch.as_tensor(out, dtype=torch.float32, device=self.device)

    def data_of(self, env_id: int) -> mujoco.MjData:
        """A host ``MjData`` of world ``env_id``'s current state, forward dynamics computed on its own model."""
        model = self.model_of(env_id)
        data = mujoco.MjData(model)
        data.qpos[:] = self.qpos[env_id].double().cpu().numpy()
        data.qvel[:] = self.qvel[env_id].double().cpu().numpy()
        data.ctrl[:] = self._last_ctrl[env_id].double().cpu().numpy()
        mujoco.mj_forward(model, data)
        return data

    def model_of(self, env_id: int) -> mujoco.MjModel:
        """A host ``MjModel`` with world ``env_id``'s physics draw."""
        model = self.model.__copy__()
        for name, values in self._fields.items():
            host = getattr(model, name)
            host[...] = values[env_id].cpu().numpy().astype(host.dtype).reshape(host.shape)
        return model

    # ------------------------------------------------------------------ parameters
    def set_physical_params(
        self,
        env_ids: Sequence[int],
        payload_kg: np.ndarray,
        com_shift_m: np.ndarray,
        friction: np.ndarray,
        kp_factor: np.ndarray,
        kd_factor: np.ndarray,
        explicit_pd: np.ndarray | None = None,
    ) -> None:
        """Per-world physical parameters, as ``MujocoCpuSim.set_physical_params`` (same meaning, same units).

        Raises:
            ConfigError: ``explicit_pd`` asks for an explicit PD law: one integrator steps every world here.
        """
        if explicit_pd is not None and np.any(explicit_pd):
            raise ConfigError(
                "explicit PD robots need the mujoco_cpu backend: MuJoCo Warp steps every world with one integrator"
            )
        ids_np = np.asarray(list(env_ids), dtype=np.int64)
        p = self._params
        p["payload_kg"][ids_np], p["com_shift_m"][ids_np], p["friction"][ids_np] = payload_kg, com_shift_m, friction
        p["kp_factor"][ids_np], p["kd_factor"][ids_np] = kp_factor, kd_factor
        ids = torch.as_tensor(ids_np, device=self.device)
        if len(ids) == 0:
            return

        def col(x: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.device)

        f, nom, base = self._fields, self._nominal, 1
        f["body_mass"][ids, base] = nom["body_mass"][base] + col(payload_kg)
        f["body_ipos"][ids, base] = nom["body_ipos"][base] + col(com_shift_m)
        f["geom_friction"][ids, :, 0] = col(friction)[:, None]
        kp, kd = col(kp_factor)[:, None], col(kd_factor)[:, None]
        f["actuator_gainprm"][ids, :, 0] = nom["actuator_gainprm"][:, 0] * kp
        f["actuator_biasprm"][ids, :, 1] = nom["actuator_biasprm"][:, 1] * kp
        f["actuator_biasprm"][ids, :, 2] = nom["actuator_biasprm"][:, 2] * kd

    def set_worlds(self, worlds: Sequence[mujoco.MjModel]) -> None:
        """Register the tile worlds: the model becomes the union of their terrain (``vmts.sim.warp_terrain``).

        Every world's state is reset to the defaults (the env calls this once, before any reset).
        """
        from vmts.sim.warp_terrain import TERRAIN_FIELDS, build_union_terrain

        union = build_union_terrain(worlds, self.robot, float(self.model.opt.timestep))
        self._build(union.model, BATCHED_FIELDS + TERRAIN_FIELDS)
        self._terrain = {
            f: torch.as_tensor(v, dtype=self._fields[f].dtype, device=self.device).reshape(
                len(worlds), *self._fields[f].shape[1:]
            )
            for f, v in union.tables.items()
        }
        self._slots = torch.as_tensor(union.slots, dtype=torch.long, device=self.device)
        self.world_ids = torch.full((self.num_envs,), -1, dtype=torch.long, device=self.device)

    def set_world(self, env_ids: Sequence[int], world_ids: Sequence[int]) -> None:
        """Move worlds onto registered tiles (their terrain slots take the tile's geoms; physics draws stay)."""
        if not self._terrain:
            raise ConfigError("no tile worlds registered: call set_worlds first")
        ids = torch.as_tensor(list(env_ids), dtype=torch.long, device=self.device)
        tiles = torch.as_tensor(list(world_ids), dtype=torch.long, device=self.device)
        count = next(iter(self._terrain.values())).shape[0]
        if len(tiles) and not (int(tiles.min()) >= 0 and int(tiles.max()) < count):
            raise ConfigError(f"world ids {tiles.tolist()} must be in [0, {count}) (the registered worlds)")
        for f, table in self._terrain.items():
            self._fields[f][ids] = table[tiles]
        # MuJoCo Warp computes the world pose of static geoms once (make_data), not every step:
        # the slots' poses are written here (unrotated geoms of the world body: position = geom_pos).
        geom_xpos = self._wp.to_torch(self._d.geom_xpos)
        slots = self._slots
        geom_xpos[ids[:, None], slots[None, :]] = self._terrain["geom_pos"][tiles][:, slots]
        self.world_ids[ids] = tiles

    def ground_heights(self, xy: torch.Tensor, top_m: float = 50.0) -> torch.Tensor:
        """[N, P] height (m) of the ground under [N, P, 2] points of every world, by the engine's own ray cast.

        Vertical rays from ``top_m`` down against the terrain geoms (group 0), each world its own
        tile: the check that the physics and the exact height query describe the same ground.
        """
        wp, mjw = self._wp, self._mjw
        n, p = xy.shape[:2]
        dev = self.device
        pnt = torch.cat([xy.to(dev, torch.float32), torch.full((n, p, 1), top_m, device=dev)], dim=-1).contiguous()
        vec = torch.zeros(n, p, 3, device=dev)
        vec[..., 2] = -1.0
        dist = torch.zeros(n, p, device=dev)
        geom = torch.zeros(n, p, dtype=torch.int32, device=dev)
        normal = torch.zeros(n, p, 3, device=dev)
        with self._scope():
            mjw.rays(
                self._m,
                self._d,
                wp.from_torch(pnt, dtype=wp.vec3),
                wp.from_torch(vec, dtype=wp.vec3),
                wp.types.vector(6, wp.float32)(1, 0, 0, 0, 0, 0),
                True,
                wp.from_torch(torch.full((p,), -1, dtype=torch.int32, device=dev)),
                wp.from_torch(dist),
                wp.from_torch(geom),
                wp.from_torch(normal, dtype=wp.vec3),
            )
        return torch.where(dist >= 0, top_m - dist, torch.full_like(dist, float("nan")))

    def close(self) -> None:
        """Nothing to release beyond what Python frees (the Warp arrays)."""
