"""Configuration and action fuzzing: can any input produce garbage or an unclear error?

    python tests/config_fuzz.py [--configs 2000] [--actions 1000] [--seed 0] [--steps 100]

Config probes change one to three keys of a task's configuration to a hostile value (NumPy
numbers, bools, numeric strings, 0, negatives, NaN, inf, 1e308, 1e-300, wrong shapes) and
build the env on a random face; an accepted configuration then runs ``--steps`` random steps.
Action probes send a bad action (NaN, inf, a wrong shape or dtype, None, a string) through a
random face at a random step. Each probe is counted as

- **finite**: accepted, and every observation, reward, per-step metric and summary number
  of the run was finite (or the bad action was refused and the env then stepped on);
- **refused**: a :class:`~mrenvs.ConfigError`, ``TypeError`` or
  :class:`~mrenvs.ActionError` whose message names the offending key (or agent/action);
- **garbage**: accepted, and some emitted number was NaN or infinite;
- **unclear**: any other exception, or a refusal that does not name the key.

Garbage and unclear should both be 0. ``tests/test_config_fuzz.py`` runs the same probes,
driven by hypothesis, over every task's keys.

``--extremes K`` adds the allowed-range probes: every numeric key of every task at the
largest and the smallest value its validation accepts (found by bisection on the
configuration alone), then ``K`` joint settings of two or three such extremes per task.
Each runs ``--extreme-steps`` random steps; it is **garbage** when a number is non-finite or
a reward, per-step metric or summary number exceeds :data:`BLOW_UP` in magnitude, and a
**hang** when building, resetting or stepping takes longer than ``--hang-seconds``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import signal
import time
import warnings
from collections import Counter
from typing import Any

import gymnasium
import numpy as np

import mrenvs
from mrenvs import ActionError, ConfigError
from mrenvs.faces.infos import SUMMARY_KEY

OUTCOMES = ("finite", "refused", "garbage", "unclear", "hang")
#: the magnitude past which an emitted number counts as a blow-up (every task's rewards and
#: metrics stay orders of magnitude below it at its accepted settings)
BLOW_UP = 1e9

#: keys left out of config probes: they pick graphs or offsets by structure, not by number
#: (their validation has its own tests), or only add data to the infos
SKIP_KEYS = {"graphs", "privileged_info"}


def config_keys(name: str) -> dict[str, Any]:
    """The configuration keys of task ``name`` with their defaults."""
    cfg = mrenvs.task_module(name).Task.Config()
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.name not in SKIP_KEYS}


def hostile_number(default: Any, rng: np.random.Generator) -> Any:
    """A number near, far from or nothing like ``default``, in some Python or NumPy type."""
    base = float(default) if isinstance(default, (int, float)) and not isinstance(default, bool) else 1.0
    kind = rng.integers(14)
    if kind == 0:
        return base * 10.0 ** rng.uniform(-300, 308) * rng.choice([-1, 1])
    if kind == 1:
        return rng.choice([0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-300, 5e-324])
    if kind == 2:
        return np.float32(base * rng.choice([0.5, 1.0, 2.0]))
    if kind == 3:
        return np.int64(max(1, round(base)) * rng.choice([1, 2, -1]))
    if kind == 4:
        return bool(rng.integers(2))
    if kind == 5:
        return str(base)
    if kind == 6:
        return None
    if kind == 7:
        return int(round(base)) * int(rng.choice([0, 1, 2, 10, -1]))
    if kind == 8:
        return np.float64(base * rng.uniform(0.1, 10.0))
    if kind == 9:
        return base * rng.uniform(-3.0, 3.0)
    if kind == 10:
        return int(rng.choice([10**6, 10**9, 10**12, 2**63, 10**400 if False else 10**30]))
    if kind == 11:
        return base * 10.0 ** rng.integers(-8, 9)
    if kind == 12:
        return np.bool_(rng.integers(2))
    return rng.choice(["", "inf", "nan", "fast"])


def hostile_value(default: Any, rng: np.random.Generator) -> Any:
    """A hostile value for a key whose default is ``default`` (numbers, flags, choices, tuples)."""
    if isinstance(default, (tuple, list)) and default:
        kind = rng.integers(4)
        if kind == 0:
            return tuple(hostile_number(v, rng) for v in default)
        if kind == 1:
            return tuple(default) + tuple(default[:1])
        if kind == 2:
            return tuple(np.float32(v) if not isinstance(v, (tuple, list)) else v for v in default)
        return hostile_number(default[0] if not isinstance(default[0], (tuple, list)) else 1.0, rng)
    if isinstance(default, str):
        return rng.choice([default, "", "bogus", None, 1, default.upper()])
    if isinstance(default, bool):
        return rng.choice([True, False, np.bool_(True), 0, 1, "True", None])
    return hostile_number(default, rng)


def _finite(value: Any, nan_is_none: bool = False, bound: float = math.inf) -> bool:
    """Whether every number in ``value`` (arrays, dicts, lists; None allowed) is finite and at
    most ``bound`` in magnitude; ``nan_is_none``: NaN counts as None (a vector face's batched
    summaries as Gymnasium's ``_add_info`` builds them)."""
    if value is None or isinstance(value, (str, bool, np.bool_)):
        return True
    if isinstance(value, dict):
        return all(_finite(v, nan_is_none, bound) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v, nan_is_none, bound) for v in value)
    arr = np.asarray(value)
    if arr.dtype == object:
        return all(_finite(v, nan_is_none, bound) for v in arr.ravel())
    if not np.issubdtype(arr.dtype, np.number):
        return True
    if nan_is_none and np.issubdtype(arr.dtype, np.floating):
        arr = arr[~np.isnan(arr)]
    return bool(np.isfinite(arr).all() and (np.abs(arr) <= bound).all())


def _finite_vector_info(info: dict[str, Any]) -> bool:
    return all(_finite(v, nan_is_none=key in (SUMMARY_KEY, "_" + SUMMARY_KEY)) for key, v in info.items())


def names_key(exc: BaseException, keys: list[str]) -> bool:
    return any(k in str(exc) for k in keys)


def _run_parallel(env: Any, rng: np.random.Generator, steps: int, seed: int,
                  bound: float = math.inf) -> bool:
    obs, infos = env.reset(seed=seed)
    ok = _finite(obs) and _finite(infos, bound=bound)
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            ok &= _finite(obs) and _finite(infos, bound=bound)
            continue
        actions = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents}
        obs, rew, _, _, infos = env.step(actions)
        ok &= _finite(obs) and _finite(rew, bound=bound) and _finite(infos, bound=bound)
    return ok


def _run_vector(env: Any, rng: np.random.Generator, steps: int, seed: int) -> bool:
    obs, info = env.reset(seed=seed)
    ok = _finite(obs) and _finite_vector_info(info)
    for _ in range(steps):
        obs, rew, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        ok &= _finite(obs) and _finite(rew) and _finite_vector_info(info)
    return ok


def probe_config(name: str, changes: dict[str, Any], face: str = "parallel", steps: int = 100,
                 seed: int = 0, bound: float = math.inf) -> tuple[str, str]:
    """``(outcome, detail)`` of building task ``name`` with ``changes`` on ``face``
    (``"parallel"`` or ``"vector"``) and running ``steps`` random steps."""
    keys = list(changes)
    rng = np.random.default_rng(seed)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if face == "vector":
                gym_id = next(iter(mrenvs.task_entry(name).gym_ids))
                env = gymnasium.make_vec(gym_id, num_envs=2, vectorization_mode="vector_entry_point",
                                         **changes)
                ok = _run_vector(env, rng, steps, seed)
            else:
                env = mrenvs.parallel_env(name, **changes)
                ok = _run_parallel(env, rng, steps, seed, bound)
    except (ConfigError, TypeError) as exc:
        if names_key(exc, keys):
            return "refused", f"{type(exc).__name__}: {exc}"
        return "unclear", f"{type(exc).__name__} not naming {keys}: {exc}"
    except Hang:
        raise
    except Exception as exc:  # noqa: BLE001 - counting what escapes is the point
        return "unclear", f"{type(exc).__name__}: {exc}"
    return ("finite", "") if ok else ("garbage", f"non-finite or |x| > {bound:g} output with {changes!r}")


BAD_ACTIONS = ("nan", "inf", "-inf", "shape", "dtype_str", "dtype_bool", "none", "complex")


def bad_action(kind: str, shape: tuple[int, ...], rng: np.random.Generator) -> Any:
    good = rng.uniform(-1, 1, shape).astype(np.float32)
    if kind in ("nan", "inf", "-inf"):
        good.flat[rng.integers(good.size)] = float(kind)
        return good
    if kind == "shape":
        return np.zeros((shape[-1] + 1,), np.float32)
    if kind == "dtype_str":
        return np.full(shape, "fast")
    if kind == "dtype_bool":
        return np.ones(shape, bool)
    if kind == "complex":
        return good.astype(complex)
    return None


ACTION_FACES = ("parallel", "aec", "gym", "vector", "sb3")


def probe_action(name: str, face: str, kind: str, seed: int = 0, warmup: int = 3) -> tuple[str, str]:
    """Send a bad action of ``kind`` through ``face`` after ``warmup`` good steps: refused with
    an :class:`ActionError` (or ``TypeError``/``ValueError`` naming the action), then the env
    must take a good action."""
    rng = np.random.default_rng(seed)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if face in ("parallel", "aec"):
                env = mrenvs.parallel_env(name) if face == "parallel" else mrenvs.aec_env(name)
                env.reset(seed=seed)
                agents = env.agents
                shape = env.action_space(agents[0]).shape

                def good():
                    if face == "parallel":
                        return env.step({a: rng.uniform(-1, 1, shape).astype(np.float32) for a in env.agents})
                    env.step(rng.uniform(-1, 1, shape).astype(np.float32))
                    return env.last()

                def bad():
                    if face == "parallel":
                        actions = {a: rng.uniform(-1, 1, shape).astype(np.float32) for a in env.agents}
                        actions[agents[rng.integers(len(agents))]] = bad_action(kind, shape, rng)
                        return env.step(actions)
                    return env.step(bad_action(kind, shape, rng))
            else:
                if face == "sb3":
                    env = mrenvs.make_vec(name, 2, mode="shared")
                    env.seed(seed)
                    env.reset()
                    shape = (env.num_envs, *env.action_space.shape)
                else:
                    gym_id = next(iter(mrenvs.task_entry(name).gym_ids))
                    env = gymnasium.make(gym_id).unwrapped if face == "gym" else gymnasium.make_vec(
                        gym_id, num_envs=2, vectorization_mode="vector_entry_point")
                    env.reset(seed=seed)
                    shape = env.action_space.shape

                def good():
                    return env.step(rng.uniform(-1, 1, shape).astype(np.float32))

                def bad():
                    return env.step(bad_action(kind, shape, rng))
            for _ in range(warmup):
                good()
            try:
                bad()
            except (ActionError, TypeError, ValueError) as exc:
                if not isinstance(exc, ActionError) and "action" not in str(exc):
                    return "unclear", f"{type(exc).__name__} not naming the action: {exc}"
            else:
                return "garbage", f"{face}: a {kind} action was accepted"
            out = good()  # the env stays usable
            if not _finite(out[0]):
                return "garbage", f"{face}: non-finite observation after a refused {kind} action"
    except Exception as exc:  # noqa: BLE001
        return "unclear", f"{type(exc).__name__}: {exc}"
    return "refused", ""


def config_probe_cases(n: int, rng: np.random.Generator) -> list[tuple[str, dict[str, Any], str]]:
    """``n`` random ``(task, changes, face)`` config probes (one to three keys changed)."""
    cases = []
    tasks = list(mrenvs.TASKS)
    for _ in range(n):
        name = tasks[rng.integers(len(tasks))]
        keys = config_keys(name)
        chosen = rng.choice(list(keys), size=int(rng.choice([1, 1, 1, 2, 3])), replace=False)
        changes = {str(k): hostile_value(keys[str(k)], rng) for k in chosen}
        face = "vector" if rng.random() < 0.1 else "parallel"
        cases.append((name, changes, face))
    return cases


class Hang(Exception):
    """A probe ran past its time limit."""


def with_time_limit(seconds: float, probe: Any) -> tuple[str, str]:
    """``probe()``, or ``("hang", ...)`` when it runs longer than ``seconds`` (SIGALRM, POSIX)."""
    def alarm(signum: int, frame: Any) -> None:
        raise Hang

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return probe()
    except Hang:
        return "hang", f"still running after {seconds:g} s"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _accepted(name: str, key: str, value: Any) -> bool:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mrenvs.task_module(name).Task.Config.from_kwargs(**{key: value})
        return True
    except (ConfigError, TypeError, ValueError):
        return False


def accepted_extremes(name: str, key: str, default: Any) -> list[Any]:
    """The largest and smallest values of numeric ``key`` that task ``name``'s validation accepts
    (bisection from the default, in log space for floats), without duplicates."""
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        return []
    is_int = isinstance(default, int)

    def edge(sign: float) -> Any:
        """The accepted value farthest from the default towards ``sign`` (+1 up, -1 down)."""
        far = sign * (10**12 if is_int else 1e308)
        if _accepted(name, key, far):
            return far
        if is_int:
            lo, hi = int(default), int(far)  # lo accepted, hi refused
            while abs(hi - lo) > 1:
                mid = (lo + hi) // 2
                lo, hi = (mid, hi) if _accepted(name, key, mid) else (lo, mid)
            return lo
        # floats: towards +inf in log space above the default; downwards first to 0 then negative
        if sign > 0:
            lo, hi = math.log10(max(default, 1e-300)), 308.0
            for _ in range(60):
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if _accepted(name, key, 10.0 ** mid) else (lo, mid)
            rounded = float(f"{10.0 ** lo:.6g}")  # a readable number where it is accepted too
            return rounded if _accepted(name, key, rounded) else 10.0 ** lo
        if _accepted(name, key, 0.0):
            return 0.0
        lo, hi = math.log10(max(default, 1e-300)), -300.0  # lo accepted; go down towards 1e-300
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if _accepted(name, key, 10.0 ** mid) else (lo, mid)
        return 10.0 ** lo

    if not _accepted(name, key, default):
        return []
    out: list[Any] = []
    for sign in (1, -1):
        value = edge(sign)
        if value != default and value not in out:
            out.append(value)
    return out


def extreme_probe_cases(joint: int, rng: np.random.Generator,
                        tasks: tuple[str, ...] | None = None) -> list[tuple[str, dict[str, Any]]]:
    """Every (task, key, accepted extreme) alone, then ``joint`` random pairs and triples of
    extremes per task (one key each); ``tasks``: these tasks only (default: every task)."""
    cases: list[tuple[str, dict[str, Any]]] = []
    for name in tasks or mrenvs.TASKS:
        extremes = {k: accepted_extremes(name, k, v) for k, v in config_keys(name).items()}
        extremes = {k: v for k, v in extremes.items() if v}
        cases += [(name, {k: x}) for k, xs in extremes.items() for x in xs]
        keys = list(extremes)
        for _ in range(joint):
            chosen = rng.choice(keys, size=min(len(keys), int(rng.choice([2, 3]))), replace=False)
            cases.append((name, {str(k): extremes[str(k)][rng.integers(len(extremes[str(k)]))]
                                 for k in chosen}))
    return cases


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--configs", type=int, default=2000)
    p.add_argument("--actions", type=int, default=1000)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--show", type=int, default=10, help="print this many garbage/unclear probes")
    p.add_argument("--extremes", type=int, default=0, metavar="K",
                   help="also probe every key at its accepted extremes, and K joint settings per task")
    p.add_argument("--extreme-steps", type=int, default=50, help="random steps per extreme probe")
    p.add_argument("--hang-seconds", type=float, default=20.0, help="a probe running longer is a hang")
    p.add_argument("--only-extremes", action="store_true", help="skip the random config and action probes")
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    shown = 0
    runs = [] if args.only_extremes else [("config", args.configs), ("action", args.actions)]
    if args.extremes or args.only_extremes:
        runs.append(("extreme", args.extremes))
    for what, count in runs:
        counts: Counter[str] = Counter()
        if what == "extreme":
            def extreme(c: tuple[str, dict[str, Any]], k: int) -> tuple[str, str]:
                outcome, detail = with_time_limit(args.hang_seconds, lambda: probe_config(
                    c[0], c[1], steps=args.extreme_steps, seed=k, bound=BLOW_UP))
                return outcome, (f"{detail} ({c[0]}, {c[1]!r})" if outcome == "hang" else detail)

            probes = [(lambda c=c, k=k: extreme(c, k)) for k, c in enumerate(extreme_probe_cases(count, rng))]
        elif what == "config":
            probes = [(lambda c=c, k=k: probe_config(*c, steps=args.steps, seed=k))
                      for k, c in enumerate(config_probe_cases(count, rng))]
        else:
            probes = []
            for k in range(count):
                name = mrenvs.TASKS[rng.integers(len(mrenvs.TASKS))]
                face = ACTION_FACES[rng.integers(len(ACTION_FACES))]
                kind = BAD_ACTIONS[rng.integers(len(BAD_ACTIONS))]
                probes.append(lambda n=name, f=face, b=kind, k=k: probe_action(n, f, b, seed=k))
        for probe in probes:
            outcome, detail = probe()
            counts[outcome] += 1
            if outcome in ("garbage", "unclear", "hang") and shown < args.show:
                shown += 1
                print(f"  {what} {outcome}: {detail[:300]}")
        print(f"{what} probes: tried {sum(counts.values())} / accepted and finite {counts['finite']} / "
              f"refused clearly {counts['refused']} / garbage {counts['garbage']} / "
              f"unclear {counts['unclear']}" + (f" / hang {counts['hang']}" if what == "extreme" else ""))
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
