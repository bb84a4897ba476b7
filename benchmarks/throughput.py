"""Batched throughput of every task, next to MPE2, VMAS and a bare NumPy floor, in one process.

    python -m benchmarks.throughput [--sizes 1,64,1024,8192] [--seconds 1.0] [--rounds 3] [--tasks all]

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

MPE2 and VMAS are in the ``bench`` extra (``pip install mpe2 vmas``); a missing one
is reported and skipped.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc
from collections.abc import Callable

import gymnasium
import numpy as np

import mrenvs
from mrenvs.core.integrator import integrate
from mrenvs.robots import Unicycle

#: Tasks whose team size is configurable run with 6 agents, like the MPE2/VMAS references.
SIX_AGENTS = {"target_enclosing": {"n_agents": 6}, "leader_following": {"n_agents": 6}}


#: the keyword of each task's paper start: every face draws a random one by default, but the
#: figures of docs/PERFORMANCE.md were measured on the paper's
PAPER_START = {"target_enclosing": {"scenario": "paper"}, "leader_following": {"scenario": "paper"},
               "manipulator_consensus": {"scenario": "paper"}, "delayed_sync": {"init_noise_deg": 0.0},
               "dislodging": {"case": "I"}}


def _make_vec(name: str, num_envs: int):
    """The native vector env of the task's team id, on the paper's scenario (see
    :data:`PAPER_START`)."""
    entry = mrenvs.task_entry(name)
    gym_id = next(g for g, f in entry.gym_ids.items() if (f if isinstance(f, str) else f[0]) == "team")
    return gymnasium.make_vec(gym_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                              **{**PAPER_START.get(name, {}), **SIX_AGENTS.get(name, {})})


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


def task_rates(name: str, num_envs: int, seconds: float, expert: bool) -> tuple[float, int]:
    venv = _make_vec(name, num_envs)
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


def mpe2_rate(num_envs: int, seconds: float) -> float | None:
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    envs = [simple_spread_v3.parallel_env(N=6, continuous_actions=True, max_cycles=25)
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


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1,64,1024,8192")
    p.add_argument("--seconds", type=float, default=1.0)
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians kept)")
    p.add_argument("--tasks", default="all")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="wall-clock time, or this process's CPU time (for a shared machine)")
    args = p.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    sizes = [int(s) for s in args.sizes.split(",")]
    tasks = list(mrenvs.TASKS) if args.tasks == "all" else args.tasks.split(",")
    med = lambda values: float(np.median(values)) if values else None  # noqa: E731
    print(f"{'env':32s} {'num_envs':>8s} {'env-steps/s':>12s} {'agent-steps/s':>14s} "
          f"{'w/ expert':>10s} {'vs VMAS':>8s} {'vs floor':>9s}")
    for size in sizes:
        mpe = mpe2_rate(size, args.seconds)
        vm_rounds: list[float] = []
        runs = {name: {"env": [], "vmas": [], "floor": [], "floor_ratio": [], "plain": [],
                       "plain_ratio": []} for name in tasks}
        agents = {}
        for _ in range(args.rounds):
            vm = vmas_rate(size, args.seconds)
            if vm is not None:
                vm_rounds.append(vm)
            for name in tasks:
                env_rate, agents[name] = task_rates(name, size, args.seconds, expert=False)
                floor = floor_rate(name, size, args.seconds)
                run = runs[name]
                run["env"].append(env_rate)
                if vm is not None:
                    run["vmas"].append(env_rate * size * agents[name] / (6 * vm))
                if floor:
                    run["floor"].append(floor)
                    run["floor_ratio"].append(floor / env_rate)
                plain = plain_floor_rate(name, size, args.seconds)
                if plain:
                    run["plain"].append(plain)
                    run["plain_ratio"].append(plain / env_rate)
        if mpe is not None:
            print(f"{'mpe2 simple_spread_v3 (N=6)':32s} {size:8d} {mpe:12.3g} {6 * mpe:14.3g}")
        vm = med(vm_rounds)
        if vm is not None:
            print(f"{'vmas simple_spread (6, cpu)':32s} {size:8d} {vm:12.3g} {6 * vm:14.3g}")
        for name in tasks:
            run, n_agents = runs[name], agents[name]
            env_rate = med(run["env"])
            exp_rate, _ = task_rates(name, size, args.seconds, expert=True)
            vs_vmas = f"{med(run['vmas']):8.2f}" if run["vmas"] else f"{'-':>8s}"
            vs_floor = f"{med(run['floor_ratio']):8.2f}x" if run["floor"] else f"{'-':>9s}"
            print(f"{name:32s} {size:8d} {env_rate * size:12.3g} {env_rate * size * n_agents:14.3g} "
                  f"{exp_rate * size:10.3g} {vs_vmas} {vs_floor}", flush=True)
            if run["floor"]:
                print(f"{'  numpy RK4 floor, ' + name:32s} {size:8d} {med(run['floor']) * size:12.3g}")
            if run["plain"]:
                print(f"{'  plain NumPy unicycle RK4':32s} {size:8d} {med(run['plain']) * size:12.3g}"
                      f"{'':35s} {med(run['plain_ratio']):8.2f}x")
    big = max(sizes)
    for name in tasks:
        print(f"peak memory {name} at {big} envs: {task_peak_memory(name, big):.1f} MiB")


if __name__ == "__main__":
    main()
