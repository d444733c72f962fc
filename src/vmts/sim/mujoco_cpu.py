"""Batched MuJoCo physics on the CPU: one ``MjModel`` per env stepped in native threads.

``mujoco.rollout`` steps every env for ``decimation`` substeps in native code with the GIL
released. The envs are cut into chunks of one model layout (one run of envs on flat ground, one
per terrain type on the curriculum, whose columns are contiguous; each run in pieces of about
``num_envs / (8 nthread)`` envs), and the calling thread and ``nthread - 1`` worker threads take
chunks from one queue until none is left, each with its own single-threaded rollout: a worker that
drew cheap robots (standing, few contacts) takes more chunks, so no core idles while another
finishes its half, and the threads meet once per policy step.
Each env owns a copy of its world's model, which makes per-env physical parameters (mass,
centre of mass, friction, PD gains) real model parameters, exactly as the engine uses them.
"""

from __future__ import annotations

import itertools
import os
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import torch
from mujoco import rollout

from vmts.errors import ConfigError
from vmts.robots.p1 import COLLISION_SENSORS, FOOT_NAMES, LEG_CAPSULES
from vmts.sim.model_info import actuated_joint_names, sensor_slice
from vmts.sim.state import SimState
from vmts.sim.worlds import array_names, copy_arrays, differing_arrays, label_runs, layout_key

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
CHUNKS_PER_THREAD = 8
"""Chunks of envs per thread and policy step: enough to even out the threads, few enough that the
Python work per rollout call stays small (``benchmarks/training_loop.py``)."""


def _mujoco_warning(message: str) -> None:
    """Route MuJoCo's warnings to Python's ``warnings``.

    MuJoCo's default prints them and appends them to ``MUJOCO_LOG.TXT`` in the working directory;
    the env detects and resets unstable worlds itself (``SimState.diverged``).
    """
    warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=1)


mujoco.set_mju_user_warning(_mujoco_warning)


class MujocoCpuSim:
    """``num_envs`` copies of MuJoCo worlds of one robot stepped by ``mujoco.rollout`` in ``nthread`` threads.

    Args:
        model: Compiled scene (robot + ground). It is copied once per env; ``set_worlds`` and
            ``set_world`` then move envs into other worlds (terrain tiles).
        num_envs: Number of parallel robots.
        decimation: Physics steps per policy step.
        nthread: Worker threads; ``None`` uses every core.
        device: Torch device of the returned tensors.

    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        decimation: int,
        nthread: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        if decimation < 1:
            raise ConfigError(f"decimation must be >= 1, got {decimation}")
        self.model = model
        self.num_envs = num_envs
        self.decimation = decimation
        self.device = torch.device(device)
        self.nthread = nthread or os.cpu_count() or 1
        self.models: list[mujoco.MjModel] = [model.__copy__() for _ in range(num_envs)]
        self._array_names = array_names(model)
        self._layouts: list[tuple] = [layout_key(model, self._array_names)]
        self._datas = [[mujoco.MjData(model) for _ in range(self.nthread)]]  # per layout, one per worker
        self._scratch = [mujoco.MjData(model)]  # per layout: kinematics outside the step (site_positions)
        self.env_layout = np.zeros(num_envs, dtype=int)
        self._set_runs([(0, num_envs, 0)])
        self._worlds: list[mujoco.MjModel] = []  # see set_worlds
        self.world_ids = np.full(num_envs, -1)
        # One single-threaded rollout per thread (rollout releases the GIL): thread 0 is the caller of
        # step(), threads 1.. are the pool's; all take chunks of every run from one queue, so several
        # runs cost no more thread synchronisation than one.
        self._rollouts = [rollout.Rollout(nthread=0) for _ in range(self.nthread)]
        self._workers = ThreadPoolExecutor(self.nthread - 1) if self.nthread > 1 else None
        self.nstate = mujoco.mj_stateSize(model, _STATE_SPEC)
        self._state = np.zeros((num_envs, self.nstate))
        self._ctrl = np.zeros((num_envs, decimation, model.nu))
        self._out_state = np.zeros((num_envs, decimation, self.nstate))
        self._out_sens = np.zeros((num_envs, decimation, model.nsensordata))
        self._qpos_slice = slice(1, 1 + model.nq)
        self._qvel_slice = slice(1 + model.nq, 1 + model.nq + model.nv)
        self._sens = {model.sensor(i).name: sensor_slice(model, i) for i in range(model.nsensor)}
        foot_force = [self._sens[f"{f}_force"].start for f in FOOT_NAMES]
        self._force_cols = foot_force + [self._sens[s].start for s in COLLISION_SENSORS]
        """Sensor columns of the contact forces that the state reduces over the substeps: feet, then links."""
        groups = {
            "base_lin_vel": ["base_lin_vel"],
            "base_ang_vel": ["base_ang_vel"],
            "foot_pos": [f"{f}_pos" for f in FOOT_NAMES],
            "foot_vel": [f"{f}_vel" for f in FOOT_NAMES],
            "tau": [f"tau_{j}" for j in actuated_joint_names(model)],
            "leg_pos": [f"{g}_pos" for g in LEG_CAPSULES],
            "leg_axis": [f"{g}_axis" for g in LEG_CAPSULES],
        }
        self._last_cols: list[int] = []
        """Sensor columns of the last substep that the state reads, grouped as ``_last_offsets`` says."""
        self._last_offsets: dict[str, slice] = {}
        for field, names in groups.items():
            cols = [c for name in names for c in range(self._sens[name].start, self._sens[name].stop)]
            self._last_offsets[field] = slice(len(self._last_cols), len(self._last_cols) + len(cols))
            self._last_cols += cols
        # Nominal parameters, the base of every randomization, and each env's current draw.
        self._body_mass0 = model.body_mass.copy()
        self._body_ipos0 = model.body_ipos.copy()
        self._gainprm0 = model.actuator_gainprm.copy()
        self._biasprm0 = model.actuator_biasprm.copy()
        self._params = {
            "payload_kg": np.zeros(num_envs),
            "com_shift_m": np.zeros((num_envs, 3)),
            "friction": model.geom_friction[:, 0].max() * np.ones(num_envs),
            "kp_factor": np.ones(num_envs),
            "kd_factor": np.ones(num_envs),
            "explicit_pd": np.zeros(num_envs, dtype=bool),
        }
        self._integrator0 = int(model.opt.integrator)
        # Start every env from the model's keyframe-free default state.
        data = self._datas[0][0]
        mujoco.mj_resetData(model, data)
        mujoco.mj_getState(model, data, self._state[0], _STATE_SPEC)
        self._state[:] = self._state[0]

    # ------------------------------------------------------------------ stepping
    def step(self, joint_targets: torch.Tensor, delay_substeps: torch.Tensor | None = None) -> SimState:
        """Advance every env by one policy step.

        Args:
            joint_targets: [N, 6] PD position targets (rad).
            delay_substeps: [N] int, substeps during which the previous targets still act
                (actuation latency, 0..decimation-1); ``None`` means no latency.

        """
        new = joint_targets.detach().to("cpu", torch.float64).numpy()
        if delay_substeps is None:
            self._ctrl[:] = new[:, None, :]
        else:
            delay = delay_substeps.to("cpu").numpy()[:, None]
            use_old = np.arange(self.decimation)[None, :] < delay
            self._ctrl[:] = np.where(use_old[..., None], self._ctrl[:, -1:, :], new[:, None, :])
        expected_time = self._state[:, 0] + self.decimation * self.model.opt.timestep
        queue = itertools.count()  # next() is atomic under the GIL: each chunk is taken once
        pool = self._workers
        helpers = [] if pool is None else [pool.submit(self._step_chunks, w, queue) for w in range(1, self.nthread)]
        self._step_chunks(0, queue)
        for h in helpers:
            h.result()
        self._state[:] = self._out_state[:, -1]
        # MuJoCo resets a world whose qpos, qvel or qacc became non-finite or huge (its time
        # restarts at 0); either way the step's physics is void.
        time_lost = np.abs(self._state[:, 0] - expected_time) > 0.5 * self.model.opt.timestep
        if np.isfinite(self._state.sum() + self._out_sens.sum()):  # a NaN or inf anywhere makes the sum one
            bad = np.zeros(self.num_envs, dtype=bool)
        else:
            bad = ~np.isfinite(self._state).all(axis=1) | ~np.isfinite(self._out_sens).all(axis=(1, 2))
        state = self.state()
        state.diverged = torch.as_tensor(time_lost | bad, device=self.device)
        return state

    def _set_runs(self, runs: list[tuple[int, int, int]]) -> None:
        """Set the runs of envs of one layout, (start, stop, layout), and the chunks the threads step them in."""
        self._runs = runs
        size = max(1, self.num_envs // (CHUNKS_PER_THREAD * self.nthread))
        self._chunks: list[tuple[int, int, int]] = []
        for start, stop, layout in runs:
            pieces = -(-(stop - start) // size)  # ceil
            bounds = np.linspace(start, stop, pieces + 1).astype(int).tolist()
            self._chunks += [(a, b, layout) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]

    @property
    def layout_runs(self) -> list[tuple[int, int, int]]:
        """The runs of consecutive envs whose models share a layout, as (start, stop, layout)."""
        return list(self._runs)

    def _step_chunks(self, worker: int, queue: Iterator[int]) -> None:
        """Step chunks taken from ``queue`` until none is left, with worker ``worker``'s rollout and data."""
        for k in queue:
            if k >= len(self._chunks):
                return
            a, b, layout = self._chunks[k]
            self._rollouts[worker].rollout(
                self.models[a:b],
                [self._datas[layout][worker]],
                self._state[a:b],
                self._ctrl[a:b],
                skip_checks=True,
                nstep=self.decimation,
                state=self._out_state[a:b],
                sensordata=self._out_sens[a:b],
            )

    def state(self) -> SimState:
        """The current state (sensors from the last step; zeros before the first step).

        Two gathers build it: the last substep's sensor columns that the state reads, and the contact
        forces' maximum over the substeps, each converted to float32 once; the fields are views of them.
        """
        n = self.num_envs
        last = self._to_torch(self._out_sens[:, -1, self._last_cols])  # [N, 48]
        forces = self._to_torch(self._out_sens[:, :, self._force_cols].max(axis=1))  # [N, 2 + 7]
        o = self._last_offsets
        qpos, qvel = self.joint_state()
        return SimState(
            qpos=qpos,
            qvel=qvel,
            base_lin_vel_b=last[:, o["base_lin_vel"]],
            base_ang_vel_b=last[:, o["base_ang_vel"]],
            foot_pos_w=last[:, o["foot_pos"]].view(n, len(FOOT_NAMES), 3),
            foot_vel_w=last[:, o["foot_vel"]].view(n, len(FOOT_NAMES), 3),
            foot_force=forces[:, : len(FOOT_NAMES)],
            link_contact_force=forces[:, len(FOOT_NAMES) :],
            joint_torque=last[:, o["tau"]],
            leg_pos_w=last[:, o["leg_pos"]].view(n, len(LEG_CAPSULES), 3),
            leg_axis_w=last[:, o["leg_axis"]].view(n, len(LEG_CAPSULES), 3),
        )

    def joint_state(self) -> tuple[torch.Tensor, torch.Tensor]:
        """[N, nq] qpos and [N, nv] qvel of the current state (cheaper than ``state()``, no sensors).

        Views of one float32 copy of the state's position and velocity columns.
        """
        q = self._to_torch(self._state[:, self._qpos_slice.start : self._qvel_slice.stop])
        nq = self._qpos_slice.stop - self._qpos_slice.start
        return q[:, :nq], q[:, nq:]

    def _to_torch(self, x: np.ndarray) -> torch.Tensor:
        """A float32 copy of ``x`` on the device (never a view of the backend's buffers)."""
        return torch.from_numpy(np.ascontiguousarray(x)).to(self.device, torch.float32, copy=True)

    # ------------------------------------------------------------------ resets
    def set_root_and_joints(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Overwrite the state of some envs.

        Args:
            env_ids: [K] env indices.
            qpos: [K, nq] positions (base position, quaternion wxyz, joints).
            qvel: [K, nv] velocities (base linear world, angular base frame, joints).

        """
        ids = env_ids.to("cpu").numpy()
        self._state[ids, self._qpos_slice] = qpos.to("cpu", torch.float64).numpy()
        self._state[ids, self._qvel_slice] = qvel.to("cpu", torch.float64).numpy()
        self._ctrl[ids] = 0.0
        self._out_sens[ids] = 0.0

    def add_base_velocity(self, env_ids: torch.Tensor, dv_w: torch.Tensor) -> None:
        """Add [K, 3] world-frame linear velocity (m/s) to the bases of some envs (pushes)."""
        ids = env_ids.to("cpu").numpy()
        start = self._qvel_slice.start
        self._state[ids, start : start + 3] += dv_w.to("cpu", torch.float64).numpy()

    def site_ids(self, names: Sequence[str]) -> list[int]:
        """Ids of the named sites (the same in every world: worlds differ in terrain only)."""
        return [self.model.site(name).id for name in names]

    def site_positions(self, env_ids: torch.Tensor, qpos: torch.Tensor, sites: Sequence[int]) -> torch.Tensor:
        """[K, S, 3] world positions (m) of sites of envs ``env_ids`` posed at [K, nq] ``qpos`` (kinematics only).

        The envs' state is not changed; used to place robots at reset.
        """
        ids = env_ids.to("cpu").numpy()
        q = qpos.detach().to("cpu", torch.float64).numpy()
        out = np.zeros((len(ids), len(sites), 3))
        for k, i in enumerate(ids.tolist()):
            model, data = self.models[i], self._scratch[self.env_layout[i]]
            data.qpos[:] = q[k]
            mujoco.mj_kinematics(model, data)
            out[k] = data.site_xpos[sites]
        return torch.as_tensor(out, dtype=torch.float32, device=self.device)

    def data_of(self, env_id: int) -> mujoco.MjData:
        """A fresh ``MjData`` of env ``env_id``: its current state and last control, forward dynamics computed."""
        model = self.models[env_id]
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, self._state[env_id], _STATE_SPEC)
        data.ctrl[:] = self._ctrl[env_id, -1]
        mujoco.mj_forward(model, data)
        return data

    def model_of(self, env_id: int) -> mujoco.MjModel:
        """The ``MjModel`` env ``env_id`` is simulated with (its world and physics draw)."""
        return self.models[env_id]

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
        """Write per-env physical parameters into the envs' own models.

        Args:
            env_ids: K env indices.
            payload_kg: [K] mass added to the base (kg).
            com_shift_m: [K, 3] shift of the base's centre of mass (m, base frame).
            friction: [K] sliding friction of every geom (MuJoCo uses the max of a pair).
            kp_factor: [K] multiplier of the PD stiffness.
            kd_factor: [K] multiplier of the PD damping.
            explicit_pd: [K] bool, robots whose PD law is evaluated explicitly (Euler integrator: each
                substep's torque from its start state); None: every robot's servos implicitly (the model's).

        """
        ids = np.asarray(env_ids, dtype=int)
        p = self._params
        p["payload_kg"][ids], p["com_shift_m"][ids], p["friction"][ids] = payload_kg, com_shift_m, friction
        p["kp_factor"][ids], p["kd_factor"][ids] = kp_factor, kd_factor
        p["explicit_pd"][ids] = False if explicit_pd is None else explicit_pd
        for i in ids.tolist():
            self._apply_params(i)

    def _apply_params(self, i: int) -> None:
        m, p, base = self.models[i], self._params, 1
        m.body_mass[base] = self._body_mass0[base] + p["payload_kg"][i]
        m.body_ipos[base] = self._body_ipos0[base] + p["com_shift_m"][i]
        m.geom_friction[:, 0] = p["friction"][i]
        m.actuator_gainprm[:, 0] = self._gainprm0[:, 0] * p["kp_factor"][i]
        m.actuator_biasprm[:, 1] = self._biasprm0[:, 1] * p["kp_factor"][i]
        m.actuator_biasprm[:, 2] = self._biasprm0[:, 2] * p["kd_factor"][i]
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER if p["explicit_pd"][i] else self._integrator0

    def set_worlds(self, worlds: Sequence[mujoco.MjModel]) -> None:
        """Register the worlds (same robot, other terrain) that ``set_world`` can move an env into.

        Worlds may have different layouts (e.g. one per terrain type, each with just the geoms it
        needs); envs are stepped in runs of one layout. Among the worlds of one layout, the arrays
        whose values differ are found here, once.

        Raises:
            ValueError: a world's robot (state, control or sensor size) is not the backend's.
        """
        sig = (self.model.nq, self.model.nv, self.model.nu, self.model.nsensordata, self.nstate)
        world_layout = []
        for k, w in enumerate(worlds):
            if (w.nq, w.nv, w.nu, w.nsensordata, mujoco.mj_stateSize(w, _STATE_SPEC)) != sig:
                raise ConfigError(
                    f"world {k} has another robot: (nq, nv, nu, nsensordata, nstate) = "
                    f"{(w.nq, w.nv, w.nu, w.nsensordata, mujoco.mj_stateSize(w, _STATE_SPEC))}, expected {sig}"
                )
            key = layout_key(w, self._array_names)
            if key not in self._layouts:
                self._layouts.append(key)
                self._datas.append([mujoco.MjData(w) for _ in range(self.nthread)])
                self._scratch.append(mujoco.MjData(w))
            world_layout.append(self._layouts.index(key))
        self._worlds = list(worlds)
        self._world_layout = np.array(world_layout, dtype=int)
        members: dict[int, list[mujoco.MjModel]] = {}
        for w, layout in zip(worlds, world_layout, strict=True):
            members.setdefault(layout, []).append(w)
        self._world_arrays = {layout: differing_arrays(ms, self._array_names) for layout, ms in members.items()}
        self.world_ids = np.full(self.num_envs, -1)  # no env is in a registered world yet

    def set_world(self, env_ids: Sequence[int], world_ids: Sequence[int]) -> None:
        """Move envs into registered worlds, keeping each env's physics draw.

        Each env keeps its own model. Between worlds of one layout only the arrays in which they
        differ (terrain geoms, heightfield data, BVH boxes: a few KB for the tiles) are copied into
        it, in place; an env entering its first world or another layout gets a copy of the world.
        """
        relayout = False
        for i, w in zip(env_ids, world_ids, strict=True):
            i, w = int(i), int(w)
            if not 0 <= w < len(self._worlds):
                raise ConfigError(f"world id {w} is not one of the {len(self._worlds)} registered worlds")
            if self.world_ids[i] == w:
                continue
            layout = int(self._world_layout[w])
            if self.world_ids[i] >= 0 and self.env_layout[i] == layout:
                copy_arrays(self.models[i], self._worlds[w], self._world_arrays[layout])
            else:
                self.models[i] = self._worlds[w].__copy__()
                relayout |= self.env_layout[i] != layout
                self.env_layout[i] = layout
            self.world_ids[i] = w
            self._apply_params(i)
        if relayout:
            self._set_runs(label_runs(self.env_layout))

    def close(self) -> None:
        """Stop the worker threads."""
        if self._workers is not None:
            self._workers.shutdown()
        for r in self._rollouts:
            r.close()
