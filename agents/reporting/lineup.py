"""What docs/RESULTS.md shows: its tasks, its policies in order, the labels of the zoo's methods."""

from __future__ import annotations

import re
from collections.abc import Iterable

import mrenvs

# experts' variants benchmarked beside the plain expert (docs/RESULTS.md's rows)
EXTRA_EXPERTS = {"manipulator_consensus": ["expert:post_T=hold", "expert:controller=pd_ct"]}
DOC_EPISODES = 20  # the episodes of docs/RESULTS.md (seeds 0-19)
#: the zoo's methods in docs/RESULTS.md's order, with the label its tables give each (the SB3 runs of
#: train.py, then BenchMARL's of agents.training.marl); a method not listed follows, by name
METHOD_LABELS = {"ppo_shared": "PPO, shared (SB3)", "ppo_residual": "residual PPO (SB3)",
                 "recurrent_ppo_shared": "RecurrentPPO, shared (sb3-contrib)",
                 "mappo_shared": "MAPPO (BenchMARL)", "ippo_shared": "IPPO (BenchMARL)",
                 "masac_shared": "MASAC (BenchMARL)", "sac_shared": "SAC, shared (SB3)"}
MIN_SEEDS = 5  # a task's rows are regenerated from the zoo once a method there has this many seeds


def zoo_tasks() -> list[str]:
    """The tasks where the zoo holds a method with at least :data:`MIN_SEEDS` seeds."""
    from ..policies.zoo import methods, seed_folders

    return [t for t in mrenvs.TASKS if any(len(seed_folders(t, m)) >= MIN_SEEDS for m in methods(t))]


def zoo_policies(task: str) -> list[str]:
    """docs/RESULTS.md's policies for ``task``: the expert (and its variants), every zoo
    method of the task (all its seeds), random and zero."""
    from ..policies.zoo import methods

    order = {m: k for k, m in enumerate(METHOD_LABELS)}
    zoo = sorted(methods(task), key=lambda m: (order.get(m, len(order)), m))
    return ["expert", *EXTRA_EXPERTS.get(task, []), *(f"zoo:{task}/{m}" for m in zoo), "random", "zero"]


#: a zoo method's name: ``<algo>_<mode>``, then a matched budget's label (``_2M``), then
#: ``_final`` for the last checkpoint
METHOD_NAME = re.compile(r"(?P<base>.+?)(?:_(?P<budget>\d+[kM]?))?(?P<final>_final)?")
#: the comparison of the headline rows (every learned method trained at the headline budget)
HEADLINE = ""


def matched_budget(method: str) -> str:
    """The matched budget a zoo method was trained at, by its name (``zoo:task/sac_shared_2M``
    and ``..._2M_final``: ``"2M"``), or :data:`HEADLINE` for a headline method and for a
    policy that is not learned (the expert, its variants, zero, random)."""
    if not method.startswith("zoo:"):
        return HEADLINE
    parts = METHOD_NAME.fullmatch(method.rsplit("/", 1)[-1])
    return parts["budget"] or HEADLINE if parts else HEADLINE


def comparison_groups(methods: Iterable[str]) -> dict[str, list[str]]:
    """The comparisons a task's methods form, by budget: the headline rows (:data:`HEADLINE`,
    first) and one per matched budget (``"2M"``), each with every policy that is not learned
    (the expert, its variants, zero and random are the references of every comparison), in
    the order given.

    Each comparison is scored on its own: an episode that ended early takes the worst value
    *its* comparison holds, so a method at a matched budget never moves a headline row."""
    methods = list(dict.fromkeys(methods))
    budgets = dict.fromkeys([HEADLINE, *(matched_budget(m) for m in methods)])
    # each in the order given (the rows of a table keep the benchmark's order)
    return {b: [m for m in methods if not m.startswith("zoo:") or matched_budget(m) == b] for b in budgets}
