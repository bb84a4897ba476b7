"""What the faces put in ``infos``: flat numeric per-step values and the episode summary.

Per step, every face reports the task's metrics (and its constraint ``cost``) as flat
numeric entries with the same keys from ``reset`` to the last step, so loggers and spec
builders (TorchRL, BenchMARL, SB3's ``info_keywords``) take them as they are. At the end
of an episode, and only then, the task's summary joins them under :data:`SUMMARY_KEY`,
a key no wrapper of the ecosystem owns (Gymnasium's and SB3's episode statistics live
under ``"episode"``).

The formats, face by face (``M`` is every name of ``task.metrics()``, ``N`` the agents):

* PettingZoo (parallel and AEC): ``infos[agent] = {M: float, ..., "cost": float}``
  (``cost`` only for a task with a constraint cost); at the end also
  ``infos[agent][SUMMARY_KEY] = summary`` (the same dict for every agent).
* Gymnasium team face: ``info[M]`` float64 ``(N,)``, ``info["cost"]`` float64 ``(N,)``;
  ego face: ``info[M]`` and ``info["cost"]`` Python floats of the learner (the face's
  ``learner``, agent 0 by default).
  At the end also ``info[SUMMARY_KEY] = summary``.
* Gymnasium vector faces: exactly what ``gymnasium.vector.SyncVectorEnv`` builds from the
  single-env infos (``VectorEnv._add_info``): ``info[M]`` ``(num_envs, N)`` (ego:
  ``(num_envs,)``) with the mask ``info["_" + M]``; where an episode ended,
  ``info[SUMMARY_KEY]`` is the dict of arrays ``_add_info`` makes of the summaries, with the
  mask ``info["_" + SUMMARY_KEY]``.
* SB3 ``VecEnv`` (:mod:`mrenvs.sb3`): the rows of a finished env carry ``SUMMARY_KEY``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: the info key of the task's end-of-episode summary, in every face
SUMMARY_KEY = "episode_summary"

#: the info key of the task's constraint cost (Safety-Gymnasium's name)
COST_KEY = "cost"


def step_values(task: Any) -> dict[str, np.ndarray]:
    """The per-step values of every env and agent, ``name -> (E, N)`` float64: the task's
    metrics, then ``cost`` when the task has one. One dict for every face, so the keys and
    their order are the same everywhere."""
    # copies: the infos outlive the step, the task's buffers do not (a task whose metrics are
    # new arrays on every call says so)
    metrics = task.metrics()
    values = dict(metrics) if getattr(task, "fresh_metrics", False) else \
        {name: np.array(v, dtype=np.float64) for name, v in metrics.items()}
    if COST_KEY in values or SUMMARY_KEY in values:
        # a metric would silently shadow the cost or the summary in every face
        raise ValueError(f"{task.name}: metric names may not be {COST_KEY!r} or {SUMMARY_KEY!r}")
    cost = task.cost()
    if cost is not None:
        values[COST_KEY] = np.array(cost, dtype=np.float64)
    return values


def agent_infos(task: Any, env_id: int, agents: list[str]) -> dict[str, dict[str, Any]]:
    """PettingZoo per-step infos of env ``env_id``: ``{agent: {name: float}}``."""
    rows = {name: v[env_id].tolist() for name, v in step_values(task).items()}
    return {agent: {name: row[j] for name, row in rows.items()} for j, agent in enumerate(agents)}


def team_info(task: Any, env_id: int) -> dict[str, Any]:
    """Gymnasium team-face info of env ``env_id``: ``{name: float64 (N,)}``."""
    return {name: v[env_id] for name, v in step_values(task).items()}


def ego_info(task: Any, env_id: int, learner: int = 0) -> dict[str, Any]:
    """Gymnasium ego-face info of env ``env_id``: ``{name: float}`` of the learner (agent
    ``learner``, 0 unless the face says otherwise)."""
    return {name: float(v[env_id, learner]) for name, v in step_values(task).items()}


def batched_info(values: dict[str, np.ndarray], ego: bool, learner: int = 0) -> dict[str, Any]:
    """What ``SyncVectorEnv`` builds from every env's :func:`team_info` (or :func:`ego_info`
    of agent ``learner``), without building them: ``{name: (E, N) or (E,), "_" + name: all True}``."""
    info: dict[str, Any] = {}
    if not values:
        return info
    masks = np.ones((len(values), next(iter(values.values())).shape[0]), dtype=np.bool_)
    for name, v, mask in zip(values, values.values(), masks):
        info[name] = v[:, learner].copy() if ego else v
        info["_" + name] = mask
    return info


__all__ = ["COST_KEY", "SUMMARY_KEY", "agent_infos", "batched_info", "ego_info", "step_values",
           "team_info"]


_SCALARS = (int, float, bool)
_SEQUENCES = {list, tuple, np.ndarray}  # an object column of these is assigned item by item


def add_vector_infos(vector_infos: dict[str, Any], env_infos: list[dict[str, Any]],
                     env_ids: list[int], num_envs: int) -> dict[str, Any]:
    """Merge the infos of several envs into a vector info, as Gymnasium's
    ``VectorEnv._add_info`` does env after env, but one key (or one block of keys) at a time.

    Types, dtypes, masks and key order are ``_add_info``'s: an array takes the type of the
    first env (in ``env_ids`` order) that has the key, nested dicts become nested dicts of
    arrays. When every env reports the same keys (a task's summaries do), the columns whose
    values all have one scalar type are filled as one block per type (each key's array is a
    row of it); anything else (mixed types, lists, ``None``, strings) is assigned item by
    item, exactly as ``_add_info``. A key that holds a dict in some envs and not in others
    is refused (``_add_info`` would build garbage). A test checks the two against each other.
    """
    first_keys = list(env_infos[0])
    uniform = all(list(info) == first_keys for info in env_infos)
    if uniform:
        columns = dict(zip(first_keys, zip(*(info.values() for info in env_infos))))
        ids_all = np.asarray(env_ids, dtype=np.intp)
        rows_of = dict.fromkeys(first_keys, ids_all)
    else:
        keys: dict[str, None] = {}
        for info in env_infos:
            keys.update(dict.fromkeys(info))
        columns, rows_of = {}, {}
        for key in keys:
            pairs = [(i, info[key]) for i, info in zip(env_ids, env_infos) if key in info]
            rows_of[key] = np.asarray([i for i, _ in pairs], dtype=np.intp)
            columns[key] = tuple(v for _, v in pairs)
    merged: dict[str, Any] = {}
    blocks: dict[type, list[str]] = {}  # scalar kind -> keys whose columns are all of it
    for key, column in columns.items():
        kinds = set(map(type, column))
        existing = vector_infos.get(key)
        kind = type(column[0])
        if kinds == {dict}:
            merged[key] = add_vector_infos({} if existing is None else existing, list(column),
                                           rows_of[key].tolist(), num_envs)
        elif dict in kinds or isinstance(existing, dict):
            raise TypeError(f"info key {key!r} holds a dict in some envs and not in others")
        elif uniform and existing is None and len(kinds) == 1 \
                and (kind in _SCALARS or issubclass(kind, np.number)):
            blocks.setdefault(kind, []).append(key)
            merged[key] = None  # filled from its block below, in key order
        else:
            array = _new_column(column[0], num_envs) if existing is None else existing
            if len(kinds) == 1 and array.dtype != object \
                    and (kind in _SCALARS or issubclass(kind, np.number)):
                array[rows_of[key]] = np.array(column, dtype=array.dtype)
            elif array.dtype == object and not kinds & _SEQUENCES:
                items = np.empty(len(column), dtype=object)  # one assignment, no broadcasting
                items[:] = column
                array[rows_of[key]] = items
            else:
                for i, v in zip(rows_of[key].tolist(), column):
                    array[i] = v
            merged[key] = array
    for kind, keys_of_kind in blocks.items():
        block = np.zeros((len(keys_of_kind), num_envs), dtype=kind)
        block[:, ids_all] = np.array([columns[k] for k in keys_of_kind], dtype=kind)
        for k, key in enumerate(keys_of_kind):
            merged[key] = block[k]
    masks = np.zeros((len(merged), num_envs), dtype=np.bool_)
    if uniform:
        masks[:, ids_all] = True
    for k, (key, array) in enumerate(merged.items()):
        mask = vector_infos.get(f"_{key}")
        if mask is None:
            mask = masks[k]
            if not uniform:
                mask[rows_of[key]] = True
        else:
            mask[rows_of[key]] = True
        vector_infos[key], vector_infos[f"_{key}"] = array, mask
    return vector_infos


def _new_column(value: Any, num_envs: int) -> np.ndarray:
    if type(value) in _SCALARS or issubclass(type(value), np.number):
        return np.zeros(num_envs, dtype=type(value))
    if isinstance(value, np.ndarray):
        return np.zeros((num_envs, *value.shape), dtype=value.dtype)
    return np.full(num_envs, fill_value=None, dtype=object)



def nan_as_none(batched: dict[str, Any]) -> dict[str, Any]:
    """A batched episode summary with every ``None`` kept as ``None``: each float array
    holding NaN where its mask is set becomes an object array (``None`` there and where the
    mask is unset, the other envs' numbers as Python floats), recursively, in place.

    Summaries never hold NaN (a value that is not defined is ``None``), but Gymnasium's
    ``_add_info`` writes a ``None`` into the float array an earlier env's number created,
    where it becomes NaN; this undoes that, so an env's ``None`` is ``None`` whichever env
    finished first.
    """
    for key, value in list(batched.items()):
        if isinstance(value, dict):
            nan_as_none(value)
            continue
        mask = batched.get(f"_{key}")
        if key.startswith("_") or mask is None or not isinstance(value, np.ndarray) \
                or value.dtype.kind != "f" or value.ndim != 1:
            continue
        undefined = np.isnan(value) & mask
        if undefined.any():
            kept = np.full(value.shape, None, dtype=object)
            defined = mask & ~undefined
            kept[defined] = value[defined].tolist()
            batched[key] = kept
    return batched
