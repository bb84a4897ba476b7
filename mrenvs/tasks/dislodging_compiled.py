"""The dislodging step by compiled kernels (``MRENVS_KERNELS=numba``), beside the NumPy reference.

:class:`CompiledStep` holds what the numba kernels of :mod:`mrenvs.tasks._numba_dislodging`
need besides the task's own arrays (stage buffers, gains, tables over the periods) and runs
the parts of :class:`~mrenvs.tasks.dislodging.Dislodging`'s step that cost most as NumPy
calls at vector-env batch sizes: the control period (RK4 of eq. 3 with the envelope kept),
the enemy on the paper's paths, the record of a sample with its failures and episode
statistics, the first sample at a reset, the reward (version 0), the metrics and the
episode-summary columns. The task's NumPy methods are the reference; each of these does the
same floating-point operations in the same order, with NumPy's own ``tan``, ``arctan2`` and
``exp`` (the vectorised transcendental functions) evaluated between the kernels or
tabulated ahead, so the results are the same bits (tests/test_kernels_dislodging.py).

Not compiled (the task keeps the NumPy step): the disturbed wheel radius (per-env gains).
The record (on both paths) and the statistics the compiled step updates lie in rows a cache
line more than a batch apart (:func:`padded_rows`).
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
from numpy.random import PCG64

from ..core.columns import ColumnBlocks
from ..core.stats import Statistic
from .dislodging_record import BAND_HIGH, BAND_LOW, FAILURE_REASONS, RECORD_LAYOUT
from .dislodging_scenario import PPF_B0, PPF_BINF, RANDOM_HIGH, RANDOM_LOW, paper_enemy

#: The statistics the compiled sample kernel updates, floats then counts, in its order
#: (:func:`mrenvs.tasks._numba_dislodging.sample_record`).
COMPILED_STATS = (("min_e_v", "max_e_v", "max_abs_e_omega", "failure_time", "in_band_since_v",
                   "in_band_since_omega", "effort", "max_abs_torque", "torque_variation",
                   "samples_at_limit", "safety_cost", "sum_e_v", "sum_sq_z_v", "sum_sq_z_omega",
                   "max_abs_z_v", "max_abs_z_omega"),
                  ("steps_outside_band", "steps_outside_funnel", "samples_after_grace"))
#: The per-step metrics, in the order of ``Dislodging.metrics`` (and of ``metrics_block``).
METRICS = ("e_v", "e_omega", "z_v", "z_omega", "funnel_margin", "band_margin", "band_violation",
           "outside_band", "transmit_v", "transmit_omega", "u1", "u2", "at_limit", "wheel_radius")
#: The numeric summary columns of ``summary_block``, in its order (the first 13 rounded to
#: 1e-9, the next 5 after the grace period).
SUMMARY_FLOATS = ("failure_time", "min_e_v", "max_e_v", "max_abs_e_omega", "convergence_time_v",
                  "convergence_time_omega", "convergence_time", "final_e_v", "final_e_omega",
                  "max_interval_v", "max_interval_omega", "min_interval_v", "min_interval_omega",
                  "rms_z_v", "rms_z_omega", "max_abs_z_v", "max_abs_z_omega", "mean_e_v",
                  "time", "safety_cost", "effort", "max_abs_torque", "torque_variation",
                  "time_outside_band", "time_outside_funnel", "saving_v", "saving_omega", "saving",
                  "fraction_at_limit")
#: The count columns of the summary, in its order (``transmissions_w``, the alias of
#: ``transmissions_omega``, in its place).
SUMMARY_COUNTS = ("steps_outside_band", "steps_outside_funnel", "transmissions_v", "transmissions_omega",
                  "transmissions_w", "transmissions_tt")
#: The record's rows the kernels write, in their order (``sample_record``'s docs): a field,
#: or ``field+1`` for its second column.
COMPILED_ROWS = ("enemy_offset", "enemy_offset+1", "cos_phi", "sin_phi", "e_v", "e_omega", "theta",
                 "cos_theta", "sin_theta", "z", "z+1", "funnel", "funnel_margin", "band_gap",
                 "band_margin", "v", "omega", "v_d", "omega_d", "channel_torque", "cos_phi_d",
                 "sin_phi_d", "t")
#: ``failure_reason`` of the episode summary by failure code, as an object array (None: no failure)
REASON_NAMES = np.array(FAILURE_REASONS, dtype=object)
#: the widths of the random starts' ranges (``random_initial_states``' map of the unit draws)
RANDOM_SPAN = RANDOM_HIGH - RANDOM_LOW
_KERNELS: list[ModuleType] = []


def kernels() -> ModuleType:
    """The numba kernels (:mod:`mrenvs.tasks._numba_dislodging`; imports numba, and compiles
    or loads them from numba's cache, on the first call). Looked up on every use, not kept on
    the task: a task pickles, a module does not."""
    if not _KERNELS:
        from importlib import import_module

        # by name: the module is a leaf (numba and NumPy only)
        _KERNELS.append(import_module(f"{__package__}._numba_dislodging"))
    return _KERNELS[0]


def padded_rows(rows: int, n: int, dtype: Any = np.float64) -> np.ndarray:
    """A ``(rows, n)`` view of a zeroed buffer whose rows lie a cache line more than ``n``
    elements apart: a compiled loop over the envs that touches many rows at once then
    spreads them over the cache's sets (at ``n = 1024``, float64 rows 8 KiB apart fall into
    the same few, and such a loop runs several times slower)."""
    return np.zeros((rows, n + 64 // np.dtype(dtype).itemsize), dtype=dtype)[:, :n]


class CompiledStep:
    """The compiled parts of the step of one :class:`~mrenvs.tasks.dislodging.Dislodging`
    (built by the task when its backend is ``"numba"``; every method takes the task)."""

    def __init__(self, task: Any) -> None:
        cfg, e = task.config, task.num_envs
        kernels()
        # the time grid of the periods k dt: the enemy of the paper's paths and the funnel's
        # decay, tabulated by NumPy so that the kernels read the same floats
        t = np.arange(int(np.ceil(task.horizon / task.dt)) + 2) * task.dt  # the simulator's periods * dt
        self.decay_table = np.ascontiguousarray(np.stack([t, np.exp(-task.ppf_rate * t)], axis=-1))
        self.enemy_table = None
        if cfg.enemy == "paper":
            path = paper_enemy(cfg.example, t, heading_trig=True)
            self.enemy_table = np.ascontiguousarray(np.stack([t, *path], axis=-1))
        # the rate pair of DynamicUnicycle.derivative (_pair_gains), the input gains (drive)
        g = task.robot._gains
        self.stage_gains = np.array([g[0], -g[4], -g[1], -g[5], g[2], g[6], g[3], g[7]])
        # the period's stage buffer (the kernels' rows STAGE_*, a cache line more than a batch apart)
        k = kernels()
        self.stage = np.zeros((k.STAGE_ROWS, e + 8))
        self.stage_half, self.stage_tan = self.stage[k.STAGE_HALF, :e], self.stage[k.STAGE_TAN, :e]
        self.half, self.tan = np.empty(e), np.empty(e)
        self.xt, self.yt, self.decay = np.empty(e), np.empty(e), np.empty(e)
        self.heading = np.empty((2, e))
        self.new = np.zeros(e, dtype=bool)
        self.rows = np.array([RECORD_LAYOUT.slice(name.split("+")[0]).start + ("+" in name)
                              for name in COMPILED_ROWS], dtype=np.int64)
        self.ppf = np.stack([PPF_B0 - PPF_BINF, PPF_BINF])
        self.band = np.concatenate([BAND_LOW, BAND_HIGH])
        self.envelope = float(task.state_envelope["robot"])
        # a torque counted at the limit (0: no limit), the first time after the grace period
        lim = task.robot.torque_limit
        self.at_limit_from = lim * (1 - 1e-12) if lim is not None else 0.0
        self.after_grace_from = cfg.grace_time - 1e-9
        # the statistics the kernel updates as rows of two buffers (their states become views)
        stats = task.stats.stats
        self.stat_rows = []
        for names, dtype in zip(COMPILED_STATS, (np.float64, np.int64)):
            rows = padded_rows(len(names), e, dtype)
            for k, name in enumerate(names):
                rows[k] = stats[name].state
                stats[name].state = rows[k]
            self.stat_rows.append(rows)
        # the same as whole (C-contiguous) buffers, for the kernels' loops over the batch
        self.stat_buffers = [rows.base for rows in self.stat_rows]
        self.scratch = np.empty((2, e))
        self.record_buffer = task._record.base  # (the record's whole C-contiguous buffer)
        assert self.record_buffer.flags.c_contiguous and self.record_buffer[:, :e].base is task._record.base
        # their start values, when these are all the statistics and each restarts at one
        # value (EpisodeStats.reset as one assignment per buffer); None: they reset themselves
        plain = set(stats) == {n for names in COMPILED_STATS for n in names} and all(
            type(stat).reset is Statistic.reset and np.ndim(stat.start()) == 0 for stat in stats.values())
        self.stat_starts = [np.array([[stats[n].start()] for n in names], dtype=rows.dtype)
                            for names, rows in zip(COMPILED_STATS, self.stat_rows)] if plain else None
        self.summary_layout(task)
        # the link's rows (C, E) that it updates in place, for the task's life (not its
        # ``transmitted``: ChangeDetector.step replaces that array)
        link = task.link
        self.link_rows = (link.held.T, link.last_time.T, link.max_interval.T, link.min_interval.T,
                          link.count.T, link.started)
        # (no rows: the statistics reset themselves)
        self.restart_starts = ([start.ravel() for start in self.stat_starts] if self.stat_starts is not None
                               else [np.zeros(0), np.zeros(0, dtype=np.int64)])
        phi_d = task._enemy_start[2]  # the enemy's heading at t = 0 (eq. 28, the first sample)
        self.heading0 = (float(np.cos(phi_d)), float(np.sin(phi_d)))
        self.all_drawn = bool(task._drawn_start.all())
        # the state address of each env's PCG64 bit generator, by the generator it belongs to
        # (a generator lives as long as its env keeps it: drawn_starts looks it up once)
        self.bit_owner: list[Any] = [None] * e
        self.bit_state = np.zeros(e, dtype=np.uintp)
        self.next_double: Any = None

    def __getstate__(self) -> dict[str, Any]:
        # the addresses and the ctypes function are this process's: a copy looks them up again
        state = dict(self.__dict__, bit_owner=[None] * len(self.bit_owner), next_double=None)
        return state

    def reset(self, task: Any, env_ids: np.ndarray, rngs: list[np.random.Generator]) -> bool:
        """``Dislodging.reset`` of the rows ``env_ids`` up to the statistics of the first
        sample, when every start is drawn from a PCG64 generator (False, nothing done: the
        task's own path, which uses the pieces below)."""
        if not self.all_drawn or not self.drawn_starts(task, env_ids, rngs):
            return False
        self.restart(task, env_ids)
        task.messages.reset(env_ids, rngs, 0.0)
        self.first_sample(task, env_ids)
        return True

    def restart(self, task: Any, env_ids: np.ndarray) -> None:
        """``Dislodging._restart`` of the rows ``env_ids`` and the link's reset, in one kernel
        call with the statistics (``EpisodeStats.reset``: at their start, unfrozen)."""
        kernels().restart_rows(env_ids, task._enemy_start, task._enemy_vel0, task.robot.params.r,
                               task.x["enemy"], task.enemy_vel, task.u_channels, task.u, task._u_sq,
                               task._u_prev, task.radius, task.at_limit, *self.link_rows,
                               task.link.transmitted.T,
                               self.stat_rows[0], self.restart_starts[0], self.stat_rows[1],
                               self.restart_starts[1], task.stats.active)
        if self.stat_starts is None:
            task.stats.reset(env_ids)

    def drawn_starts(self, task: Any, rows: np.ndarray, rngs: list[np.random.Generator]) -> bool:
        """``random_initial_states`` of the generators ``rngs`` into the robots ``rows``:
        the draws through the PCG64 bit generators' ctypes interface, one kernel call for
        every env (the same draws, tests/test_kernels_dislodging.py); False (nothing drawn)
        unless every generator is a PCG64, NumPy's default."""
        owner, state = self.bit_owner, self.bit_state
        for i, rng in zip(rows.tolist(), rngs):
            if owner[i] is not rng:
                bits = rng.bit_generator
                if type(bits) is not PCG64:
                    return False
                state[i], owner[i] = bits.ctypes.state_address, rng
                self.next_double = bits.ctypes.next_double  # (PCG64's, one for all)
        k, n = kernels(), len(rows)
        draw, (heading, cos, sin) = np.empty((n, 5)), np.empty((3, n))
        k.drawn_starts(self.next_double, rows, state, RANDOM_LOW, RANDOM_SPAN, draw, heading)
        k.robots_behind_enemy(rows, draw, np.cos(heading, out=cos), np.sin(heading, out=sin),
                              task._enemy_start, task.x["robot"])
        return True

    def apply_action(self, task: Any, action: np.ndarray) -> bool:
        """``Dislodging.apply_action`` of the pursuer's torques when the message channel is
        ideal (False: the task's NumPy path, which also takes the enemy's action)."""
        if task.messages.active or task.config.enemy == "agent":
            return False
        lim = task.robot.torque_limit
        task.u_channels = np.empty((task.num_envs, 2))  # (a new array every step, as NumPy's copy)
        kernels().received_torques(action[:, 0, :], task.t, *self.link_rows,
                                   task.link.transmitted.T, task.u_channels, task.u,
                                   lim if lim is not None else 0.0)
        return True

    def period(self, task: Any, x: dict[str, np.ndarray], substeps: int) -> dict[str, np.ndarray]:
        """One control period of the state ``x`` (the task's), in place: ``substeps`` RK4
        steps of eq. 3 with the torques held, NumPy's ``tan`` of the half headings between
        the stages, the envelope kept as :func:`mrenvs.core.envelope.keep_inside` keeps it
        (so the simulator's check after the period finds every env inside); returns ``x``."""
        k = kernels()
        robot = x["robot"].T  # (5, E), C-contiguous (the state is column-major)
        h = task.dt / substeps  # (mrenvs.core.integrator.integrate)
        buf, half, tan = self.stage, self.stage_half, self.stage_tan
        k.period_start(robot, task.u, buf)
        for j in range(substeps):
            for stage in range(4):
                np.tan(half, out=tan)
                k.rk4_stage(stage, h, buf, self.stage_gains, robot, j == substeps - 1, self.envelope,
                            task.left_envelope)
        return x

    def paper_enemy(self, task: Any) -> bool:
        """The enemy on the paper's path at the end of the period, from the table; False
        (the task computes it) off the paper's paths or off the table's grid."""
        if self.enemy_table is None or not kernels().enemy_from_table(
                task.t, task.dt, self.enemy_table, task.x["enemy"], task.enemy_vel, self.heading,
                task.config.example == 2):
            return False
        task._enemy_heading = (self.heading[0], self.heading[1])
        return True

    def post_step(self, task: Any) -> None:
        """``Dislodging.post_step``: the record of the sample, its failures and statistics."""
        k, g, x = kernels(), task.geom, task.x
        robot, enemy, half, tan = x["robot"].T, x["enemy"], self.half, self.tan
        np.multiply(robot[2], 0.5, out=half)
        np.tan(half, out=tan)
        k.geometry_offsets(robot, enemy, tan, task._record, self.rows, self.xt, self.yt)
        e_w = np.arctan2(self.yt, self.xt, out=g.e_omega)                  # eq. 7
        if not k.theta_and_decay(task.t, task.dt, self.decay_table, e_w, robot, enemy, g.theta, half,
                                 self.decay):                               # eq. 28, eq. 14
            np.exp(-task.ppf_rate * task.t, out=self.decay)
        np.tan(half, out=tan)
        cos_d, sin_d = task._enemy_heading
        k.sample_record(
            task.t, robot, enemy, task.enemy_vel, task.u_channels, cos_d, sin_d, tan, self.decay,
            self.ppf, self.band, self.record_buffer, self.rows, task._outside, task.left_envelope,
            task.failed, task.failure_code, self.new, task.u, task._u_prev, task._u_sq,
            self.at_limit_from, task.at_limit, task.step_dt, self.after_grace_from, task.stats.active,
            *self.stat_buffers, self.scratch)

    def first_sample(self, task: Any, rows: np.ndarray) -> None:
        """``Dislodging._first_sample`` of the envs ``rows`` and its writing."""
        k, robot, enemy, n = kernels(), task.x["robot"], task._enemy_start, len(rows)
        xt, yt, e_w, theta, half = np.empty((5, n))
        np.multiply(robot[rows, 2], 0.5, out=half)
        k.first_offsets(rows, robot, enemy, np.tan(half, out=half), task._record, self.rows, xt, yt)
        np.arctan2(yt, xt, out=e_w)                                           # eq. 7
        k.first_theta(rows, robot, e_w, enemy[2], theta, half)                # eq. 28
        k.first_record(rows, robot, enemy, e_w, theta, np.tan(half, out=half), task._enemy_vel0,
                       *self.heading0, float(self.decay_table[0, 1]), self.ppf, self.band, task._record,
                       self.rows, task._outside, task.failure_code, task.failed, task._first, task.step_dt)

    def reward(self, task: Any, z_scales: tuple[float, float]) -> np.ndarray:
        """The reward ``(E, N)`` of either version (``Dislodging.reward``; the enemy's is
        minus the pursuer's)."""
        cfg, z, r = task.config, task.geom.z, np.empty(task.num_envs)
        kernels().reward(z[:, 0], z[:, 1], task._u_sq, task.failed, task.link.transmitted, task.t, *z_scales,
                         cfg.effort_weight, task.u_ref**2, task.step_dt, float(cfg.comm_weight),
                         float(cfg.failure_penalty), cfg.reward_version, task._step_cost_bound,
                         float(task.horizon_steps), r)
        return np.stack([r, -r], axis=-1) if task.n_agents == 2 else r[:, None]

    def saturated_observation(self, task: Any, low: np.ndarray, high: np.ndarray) -> np.ndarray | None:
        """``BatchedSim.observe`` of ``Dislodging.observe`` without an observation channel:
        float32 ``(E, N, obs_dim)`` saturated into ``[low, high]`` (None: bounds per agent)."""
        if low.ndim != 1 or high.ndim != 1:
            return None
        out = np.empty((task.num_envs, task.n_agents, low.shape[0]), dtype=np.float32)
        kernels().saturated_observation(task._record, low, high, out[:, 0])
        if task.n_agents > 1:  # every agent observes the same row
            out[:, 1:] = out[:, :1]
        return out

    def cost(self, task: Any) -> np.ndarray:
        """``Dislodging.cost``: ``(E, N)``."""
        out = np.empty((task.num_envs, task.n_agents))
        kernels().cost_block(task.t, self.after_grace_from, task.outside_band, out)
        return out

    def metrics(self, task: Any) -> dict[str, np.ndarray]:
        """``Dislodging.metrics``: ``name -> (E, N)``."""
        e = task.num_envs  # (rows a cache line more than a batch apart, as padded_rows)
        block = np.empty((len(METRICS), e + 8))
        kernels().metrics_block(self.record_buffer, self.rows, task.outside_band, task.link.transmitted,
                                task.u, task.at_limit, task.radius, block)
        stacked = block[:, :e, None]
        if task.n_agents > 1:
            stacked = np.repeat(stacked, task.n_agents, axis=2)
        return dict(zip(METRICS, stacked))

    def summary_layout(self, task: Any) -> None:
        """The blocks of :meth:`summary_columns`: the settings that are floats join the float
        block (a row of the same value), ``None`` ones the object block (with the failure
        reasons), any other stays a column of its own; ``setting_rows`` says where each
        setting's column is, in their order (the summary's first columns)."""
        settings = task._settings
        self.float_settings = tuple(k for k, v in settings.items() if type(v) is float)
        none_settings = tuple(k for k, v in settings.items() if v is None)
        self.setting_values = np.array([[settings[k]] for k in self.float_settings], dtype=np.float64)
        self.setting_rows = [("float", self.float_settings.index(k)) if k in self.float_settings
                             else ("object", none_settings.index(k)) if k in none_settings else ("own", k)
                             for k in settings]
        self.float_names = (*self.float_settings, *SUMMARY_FLOATS)
        self.object_names = (*none_settings, "failure_reason")

    def summary_columns(self, task: Any, ids: np.ndarray) -> dict[str, Any]:
        """``Dislodging.summary_columns``: the same columns in the same order, as blocks
        (:class:`~mrenvs.core.columns.ColumnBlocks`: floats, counts, failures, objects)."""
        n, link, g, settings = len(ids), task.link, task.geom, len(self.float_settings)
        floats = np.empty((len(self.float_names), n))
        floats[:settings] = self.setting_values
        ints = np.empty((len(SUMMARY_COUNTS), n), dtype=np.int64)
        kernels().summary_block(ids, task.t, task.step_dt, task.failed, *self.stat_rows, task._first,
                                g.e_v, g.e_omega, link.count.T, link.max_interval.T, link.min_interval.T,
                                floats[settings:], ints)
        failed = task.failed[ids][None]
        objects = np.empty((len(self.object_names), n), dtype=object)  # (None)
        objects[-1] = REASON_NAMES[task.failure_code[ids]]
        blocks = {"float": floats, "object": objects, "own": task._settings}
        columns = {name: blocks[block][row] for name, (block, row) in zip(task._settings, self.setting_rows)}
        columns.update(zip(SUMMARY_FLOATS, floats[settings:]))
        columns.update(zip(SUMMARY_COUNTS, ints))
        columns["failure"], columns["failure_reason"] = failed[0], objects[-1]
        return ColumnBlocks(columns, [(np.float64, self.float_names, floats),
                                      (np.int64, SUMMARY_COUNTS, ints), (np.bool_, ("failure",), failed),
                                      (object, self.object_names, objects)])


__all__ = ["COMPILED_STATS", "METRICS", "REASON_NAMES", "CompiledStep", "kernels", "padded_rows"]
