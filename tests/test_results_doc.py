"""The results pages' generated parts: the library defaults settings are read against, and
the table of every method at a matched budget."""

from __future__ import annotations

import numpy as np
import pytest

from agents.evaluation.benchmark import Result, write_aggregate
from agents.reporting import results_doc


@pytest.mark.parametrize(("algo", "net_arch", "key", "value"), [
    ("ppo", [64, 64], "n_steps", 2048), ("sac", [256, 256], "learning_starts", 100)])
def test_library_defaults_are_the_algorithms_own(algo, net_arch, key, value):
    """A zoo seed's settings are shown against its own algorithm's defaults, read from the
    installed SB3: SAC's are not PPO's."""
    pytest.importorskip("stable_baselines3")
    defaults = results_doc.library_defaults({"algo": algo})
    assert defaults["policy_kwargs.net_arch"] == net_arch
    assert defaults[key] == value


def _result(policy: str, value: float, early: bool, seeds: list[int]) -> Result:
    import mrenvs

    keys = mrenvs.task_entry("target_enclosing").main_metrics
    return Result("target_enclosing", policy, [{k: value for k in keys} for _ in seeds], np.zeros(0),
                  np.zeros(0), 0.0, seeds=seeds, ended_early=[early] * len(seeds))


def test_the_matched_section_lists_every_method_at_its_budget(tmp_path):
    pytest.importorskip("rliable")
    seeds = list(range(4))
    results = [_result("expert", 1.0, False, seeds), _result("zero", 3.0, False, seeds)]
    results += [_result(f"zoo:target_enclosing/ppo_shared/seed_{k}", 0.5, False, seeds) for k in range(2)]
    for method, value in (("ppo_shared_2M", 0.5), ("sac_shared_2M", 2.0)):
        results += [_result(f"zoo:target_enclosing/{method}/seed_{k}", value, False, seeds) for k in range(2)]
    write_aggregate(results, tmp_path)
    text = results_doc.matched_section("target_enclosing", tmp_path)
    assert text.startswith("## Every method at 2M agent-steps")
    table = [line for line in text.splitlines() if line.startswith("| ")]
    assert any(line.startswith("| PPO, shared (SB3), 2M agent-steps | **better**") for line in table)
    assert any(line.startswith("| SAC, shared (SB3), 2M agent-steps | worse") for line in table)
    assert not any("PPO, shared (SB3) |" in line for line in table)  # the headline row is not here
    assert results_doc.matched_section("target_enclosing", tmp_path / "none") == ""
