"""Batched throughput of every task, next to MPE2, VMAS and a bare NumPy floor, in one process.

    python -m benchmarks.throughput [--sizes 1,64,1024,8192] [--seconds 1.0] [--rounds 3] [--tasks all]
                                    [--start paper|random|both]

For each task and ``num_envs``: env-steps/s and agent-steps/s of the native vector
env (``gymnasium.make_vec``) with uniform random actions and with the batched expert
in the loop, and the peak memory (tracemalloc) of a few steps at the largest size.
In the same run: MPE2 ``simple_spread_v3`` (N = 6, continuous; it has no batch, so
``num_envs`` copies are stepped in a loop, up to 64 copies), VMAS ``simple_spread``
(6 agents, CPU, torch) and the bare NumPy floor: the task's own robot model
integrated by the same RK4 with the same sub-steps and nothing else, on random states
(components uniform in [-pi, pi]) and random inputs. Ratios are
against VMAS (agent-steps/s) and against the floor (env-steps/s). For the unicycle tasks
a second floor is printed: the textbook NumPy unicycle (``np.cos``/``np.sin``, one
``np.stack``), the "bare NumPy RK4 unicycle step" that issue 8 quotes at 1.1e6 env-steps/s;
mrenvs's own unicycle model is ~3x faster than it (:func:`mrenvs.core.trig.cos_sin`).

The machine's speed drifts by 10-30 % within minutes, so every figure is the median of
``--rounds`` interleaved rounds (VMAS, then each task and its floor, then again), and
each rate is the median of five timing windows; a ratio is the median of the per-round
ratios, each measured a few seconds apart.

``--start`` picks the starts: ``paper`` (the paper's scenario of every task, the figures
docs/PERFORMANCE.md compares over time), ``random`` (what a user gets from
``gymnasium.make_vec("mrenvs/<Task>-v0", num_envs=...)``: the default random starts, every
env autoreset when its episode ends, the flat vector infos; rows marked ``(random)``) or
``both``. The autoresets are part of the timed steps in both.

JaxMARL's MPE ``simple_spread`` (N = 6, continuous, ``jit(vmap(step))`` inside ``lax.scan``
on the CPU) is a second reference where ``jax`` and ``jaxmarl`` are installed.

MPE2, VMAS, jax and JaxMARL are in the ``bench`` extra (``pip install "mrenvs[bench]"``); a
missing one is reported and skipped. The kernel backend (the compiled steps of the arm tasks
and of dislodging) is that of ``MRENVS_KERNELS`` (:mod:`mrenvs.robots.kernels`), or
``--kernels``; it is printed first.
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc
from collections.abc import Callable

import gymnasium
import numpy as np

import mrenvs
from mrenvs.core.integrator import integrate
from mrenvs.robots import Unicycle
from mrenvs.robots.kernels import BACKENDS, ENV_VAR, kernel_backend

#: Tasks whose team size is configurable run with 6 agents, like the MPE2/VMAS references.
SIX_AGENTS = {"target_enclosing": {"n_agents": 6}, "leader_following": {"n_agents": 6}}


#: the keyword of each task's paper start: every face draws a random one by default, but the
#: figures of docs/PERFORMANCE.md were measured on the paper's
PAPER_START = {"target_enclosing": {"scenario": "paper"}, "leader_following": {"scenario": "paper"},
               "manipulator_consensus": {"scenario": "paper"}, "delayed_sync": {"init_noise_deg": 0.0},
               "dislodging": {"case": "I"}}


#: the starts ``--start`` can time: the paper's scenario, or the default random starts
STARTS = ("paper", "random")


def _make_vec(name: str, num_envs: int, start: str = "paper"):
    """The native vector env of the task's team id, on the paper's scenario (see
    :data:`PAPER_START`) or, with ``start="random"``, on the defaults a user gets."""
    entry = mrenvs.task_entry(name)
    gym_id = next(g for g, f in entry.gym_ids.items() if (f if isinstance(f, str) else f[0]) == "team")
    paper = PAPER_START.get(name, {}) if start == "paper" else {}
    return gymnasium.make_vec(gym_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                              **{**paper, **SIX_AGENTS.get(name, {})})


#: the timer of :func:`rate`: wall-clock by default; ``--clock cpu`` counts this process's CPU
#: time (every workload here runs on one thread), which a machine shared with other jobs
#: disturbs far less than the wall clock
CLOCK = time.perf_counter


def rate(step: Callable[[], None], seconds: float, min_steps: int = 3, windows: int = 5) -> float:
    """Calls of ``step`` per second: the median of ``windows`` windows of ``seconds / windows``
    (a short stall of the machine spoils one window, not the figure)."""
    step()  # warm-up
    rates = []
    for _ in range(windows):
        n, start = 0, CLOCK()
        while n < min_steps or CLOCK() - start < seconds / windows:
            step()
            n += 1
        rates.append(n / (CLOCK() - start))
    return float(np.median(rates))


def task_rates(name: str, num_envs: int, seconds: float, expert: bool,
               start: str = "paper") -> tuple[float, int]:
    """Env-steps/s of one env of the batch (multiply by ``num_envs``) and the team size."""
    venv = _make_vec(name, num_envs, start)
    obs, _ = venv.reset(seed=0)
    n_agents = venv.sim.task.n_agents
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, size=(8,) + venv.action_space.shape).astype(np.float32)
    state = {"k": 0, "obs": obs}
    if expert:
        from baselines import make_expert

        policy = make_expert(venv)

        def step() -> None:
            state["obs"], *_ = venv.step(policy.act(state["obs"]))
    else:
        def step() -> None:
            venv.step(pool[state["k"] % 8])
            state["k"] += 1
    return rate(step, seconds), n_agents


def task_peak_memory(name: str, num_envs: int) -> float:
    """Peak traced memory (MiB) of building, resetting and stepping ``num_envs`` envs."""
    tracemalloc.start()
    venv = _make_vec(name, num_envs)
    venv.reset(seed=0)
    a = np.zeros(venv.action_space.shape, np.float32)
    for _ in range(3):
        venv.step(a)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def floor_rate(name: str, num_envs: int, seconds: float) -> float | None:
    """Env-steps/s of RK4 on the task's robot model alone (same shapes and sub-steps)."""
    task = _make_vec(name, num_envs).sim.task
    robot = getattr(task, "robot", None) or getattr(task, "arm", None)
    if robot is None:
        return None
    n = task.n_agents
    dt = task.dt  # the control period: one RK4 integration of the robot model
    substeps = task.config.substeps
    # representative data: every state component uniform in [-pi, pi] (headings, joint angles),
    # inputs in [-1, 1]. A constant state (all headings 0.1) takes sin/cos's fastest path and
    # overstates the floor by ~1.5x (1.6e6 instead of 1.0e6 env-steps/s at 1024 unicycle envs).
    rng = np.random.default_rng(0)
    x = {"s": rng.uniform(-np.pi, np.pi, (num_envs, n, robot.state_dim))}
    u = rng.uniform(-1.0, 1.0, (num_envs, n, robot.input_dim))

    def f(t, y):
        return {"s": robot.derivative(y["s"], u)}

    def step() -> None:
        x["s"] = integrate(f, 0.0, x, dt, substeps)["s"]
    return rate(step, seconds)


def plain_unicycle(state: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """The unicycle ``(v cos theta, v sin theta, omega)`` written the textbook way."""
    theta, v = state[..., 2], inputs[..., 0]
    return np.stack([v * np.cos(theta), v * np.sin(theta), inputs[..., 1]], axis=-1)


def plain_floor_rate(name: str, num_envs: int, seconds: float) -> float | None:
    """Env-steps/s of RK4 on :func:`plain_unicycle` (unicycle tasks only, else None)."""
    task = _make_vec(name, num_envs).sim.task
    if not isinstance(getattr(task, "robot", None), Unicycle):
        return None
    rng = np.random.default_rng(0)
    x = {"s": rng.uniform(-np.pi, np.pi, (num_envs, task.n_agents, 3))}
    u = rng.uniform(-1.0, 1.0, (num_envs, task.n_agents, 2))

    def step() -> None:
        x["s"] = integrate(lambda t, y: {"s": plain_unicycle(y["s"], u)}, 0.0, x, task.dt,
                           task.config.substeps)["s"]
    return rate(step, seconds)


def mpe2_simple_spread():
    """MPE2's ``simple_spread`` module: ``simple_spread_v3``, or ``simple_spread_v4`` where the
    installed mpe2 (1.2) ships that instead; None where mpe2 is not installed."""
    try:
        import mpe2
    except ImportError:
        return None
    import importlib

    for version in ("simple_spread_v3", "simple_spread_v4"):
        try:
            return importlib.import_module(f"mpe2.{version}")
        except ImportError:
            continue
    raise ImportError(f"mpe2 {getattr(mpe2, '__version__', '?')} has neither simple_spread_v3 nor v4")


def mpe2_rate(num_envs: int, seconds: float) -> float | None:
    simple_spread = mpe2_simple_spread()
    if simple_spread is None:
        return None
    envs = [simple_spread.parallel_env(N=6, continuous_actions=True, max_cycles=25)
            for _ in range(min(num_envs, 64))]
    rng = np.random.default_rng(0)
    for e in envs:
        e.reset(seed=0)
    agents = envs[0].possible_agents
    pool = rng.uniform(0, 1, size=(64, len(agents), 5)).astype(np.float32)
    k = {"i": 0}

    def step() -> None:
        for e in envs:
            if not e.agents:
                e.reset()
            e.step({a: pool[k["i"] % 64, j] for j, a in enumerate(agents)})
            k["i"] += 1
    return rate(step, seconds) * len(envs)


def vmas_rate(num_envs: int, seconds: float) -> float | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(1)
    env = vmas.make_env("simple_spread", num_envs=num_envs, device="cpu", continuous_actions=True,
                        n_agents=6, seed=0, max_steps=None)
    env.reset()
    gen = torch.Generator().manual_seed(0)
    pool = [[torch.rand(num_envs, 2, generator=gen) * 2 - 1 for _ in range(6)] for _ in range(4)]
    k = {"i": 0}

    def step() -> None:
        env.step(pool[k["i"] % 4])
        k["i"] += 1
    return rate(step, seconds) * num_envs


def jaxmarl_rate(num_envs: int, seconds: float) -> float | None:
    """Env-steps/s of JaxMARL's MPE ``simple_spread`` (N = 6, continuous actions) on the CPU:
    ``jit(vmap(step))`` over ``num_envs`` envs inside a ``lax.scan`` of 25 steps (its own
    autoreset), random actions; None where ``jax`` or ``jaxmarl`` is missing."""
    try:
        import jax
        import jaxmarl
    except ImportError:
        return None
    jax.config.update("jax_platform_name", "cpu")
    env = jaxmarl.make("MPE_simple_spread_v3", num_agents=6, num_landmarks=6, action_type="Continuous")
    horizon = 25
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    _, states = jax.vmap(env.reset)(keys)
    shape = {a: env.action_space(a).shape for a in env.agents}

    def one(carry, key):
        state, k = carry
        acts = {a: jax.random.uniform(jax.random.fold_in(key, j), (num_envs, *shape[a]))
                for j, a in enumerate(env.agents)}
        step_keys = jax.random.split(k, num_envs)
        _, state, _, _, _ = jax.vmap(env.step)(step_keys, state, acts)
        return (state, jax.random.fold_in(k, 1)), None

    @jax.jit
    def scan(state, key):
        (state, _), _ = jax.lax.scan(one, (state, key), jax.random.split(key, horizon))
        return state

    box = {"s": states, "k": jax.random.PRNGKey(1)}

    def step() -> None:
        box["k"] = jax.random.fold_in(box["k"], 0)
        box["s"] = scan(box["s"], box["k"])
        jax.block_until_ready(box["s"])
    return rate(step, seconds) * horizon * num_envs


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def main(argv: list[str] | None = None) -> dict:
    """Prints the table; returns the medians, ``{(name, start, size): {...}}`` (``name`` also
    ``"vmas"``, ``"jaxmarl"``, ``"mpe2"`` with start None)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1,64,1024,8192")
    p.add_argument("--seconds", type=float, default=1.0)
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians kept)")
    p.add_argument("--tasks", default="all")
    p.add_argument("--start", choices=(*STARTS, "both"), default="both",
                   help="the paper's starts, the default random starts with autoresets (what "
                        "gymnasium.make_vec gives a user), or both")
    p.add_argument("--no-floor", action="store_true", help="skip the NumPy floors")
    p.add_argument("--no-memory", action="store_true", help="skip the peak-memory lines")
    p.add_argument("--kernels", choices=BACKENDS, default=None,
                   help="the kernel backend: numba compiles the steps of the arm tasks and of "
                        "dislodging (sets MRENVS_KERNELS; default: its value, else numpy)")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="wall-clock time, or this process's CPU time (for a shared machine)")
    args = p.parse_args(argv)
    if args.kernels is not None:
        os.environ[ENV_VAR] = args.kernels
    print(f"arm kernel backend: {kernel_backend()} ({ENV_VAR})")
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    sizes = [int(s) for s in args.sizes.split(",")]
    tasks = list(mrenvs.TASKS) if args.tasks == "all" else args.tasks.split(",")
    starts = STARTS if args.start == "both" else (args.start,)
    rows = [(name, start) for name in tasks for start in starts]
    result: dict = {}
    print(f"{'env':32s} {'num_envs':>8s} {'env-steps/s':>12s} {'agent-steps/s':>14s} "
          f"{'w/ expert':>10s} {'vs VMAS':>8s} {'vs floor':>9s} {'expert/env':>10s} {'vs JaxMARL':>10s}")
    for size in sizes:
        mpe = mpe2_rate(size, args.seconds)
        vm_rounds: list[float] = []
        jx_rounds: list[float] = []
        runs = {row: {"env": [], "expert": [], "expert_ratio": [], "vmas": [], "jaxmarl": [],
                      "floor": [], "floor_ratio": [], "plain": [], "plain_ratio": []} for row in rows}
        agents = {}
        for _ in range(args.rounds):
            vm = vmas_rate(size, args.seconds)
            if vm is not None:
                vm_rounds.append(vm)
            jx = jaxmarl_rate(size, args.seconds)
            if jx is not None:
                jx_rounds.append(jx)
            for name, start in rows:
                env_rate, agents[name] = task_rates(name, size, args.seconds, False, start)
                exp_rate, _ = task_rates(name, size, args.seconds, True, start)
                run = runs[name, start]
                run["env"].append(env_rate)
                run["expert"].append(exp_rate)
                run["expert_ratio"].append(exp_rate / env_rate)
                if vm is not None:
                    run["vmas"].append(env_rate * size * agents[name] / (6 * vm))
                if jx is not None:
                    run["jaxmarl"].append(env_rate * size * agents[name] / (6 * jx))
                if args.no_floor or start != starts[0]:
                    continue
                floor = floor_rate(name, size, args.seconds)
                if floor:
                    run["floor"].append(floor)
                    run["floor_ratio"].append(floor / env_rate)
                plain = plain_floor_rate(name, size, args.seconds)
                if plain:
                    run["plain"].append(plain)
                    run["plain_ratio"].append(plain / env_rate)
        if mpe is not None:
            print(f"{'mpe2 simple_spread (N=6)':32s} {size:8d} {mpe:12.3g} {6 * mpe:14.3g}")
            result["mpe2", None, size] = {"env": mpe}
        vm = _median(vm_rounds)
        if vm is not None:
            print(f"{'vmas simple_spread (6, cpu)':32s} {size:8d} {vm:12.3g} {6 * vm:14.3g}")
            result["vmas", None, size] = {"env": vm}
        jx = _median(jx_rounds)
        if jx is not None:
            print(f"{'jaxmarl mpe simple_spread (6)':32s} {size:8d} {jx:12.3g} {6 * jx:14.3g}")
            result["jaxmarl", None, size] = {"env": jx}
        for name, start in rows:
            run, n_agents = runs[name, start], agents[name]
            med = {key: _median(values) for key, values in run.items()}
            result[name, start, size] = med
            env_rate = med["env"]
            cell = lambda key, fmt: f"{med[key]:{fmt}}" if med[key] is not None else "-"  # noqa: E731
            label = name if start == "paper" else f"{name} (random)"
            print(f"{label:32s} {size:8d} {env_rate * size:12.3g} {env_rate * size * n_agents:14.3g} "
                  f"{med['expert'] * size:10.3g} {cell('vmas', '.2f'):>8s} "
                  f"{cell('floor_ratio', '.2f') + ('x' if med['floor_ratio'] else ''):>9s} "
                  f"{cell('expert_ratio', '.2f'):>10s} {cell('jaxmarl', '.2f'):>10s}", flush=True)
            if med["floor"]:
                print(f"{'  numpy RK4 floor, ' + name:32s} {size:8d} {med['floor'] * size:12.3g}")
            if med["plain"]:
                print(f"{'  plain NumPy unicycle RK4':32s} {size:8d} {med['plain'] * size:12.3g}"
                      f"{'':35s} {med['plain_ratio']:8.2f}x")
    for missing, install in (("mpe2", "mpe2"), ("vmas", "vmas"), ("jaxmarl", "jax jaxmarl")):
        if not any(key[0] == missing for key in result):
            print(f"{missing}: not installed, skipped (pip install {install})")
    if not args.no_memory:
        big = max(sizes)
        for name in tasks:
            print(f"peak memory {name} at {big} envs: {task_peak_memory(name, big):.1f} MiB")
    return result


if __name__ == "__main__":
    main()
