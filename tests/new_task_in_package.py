"""Run by tests/test_new_task.py in a copy of the package to which only the walk-through task's
three files were added (``mrenvs/tasks/consensus.py``, ``mrenvs/consensus_v0.py``,
``docs/tasks/consensus.md``): everything a task gets from them, run as a user would, one
process. ``python tests/new_task_in_package.py OUT`` with the copy first on ``PYTHONPATH`` and
the copy's folder as the working directory; writes ``OUT/report.json``. With a second argument
``benchmarl``, the BenchMARL task instead (the task has no task file there), ``OUT/benchmarl.json``.
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

TASK = "consensus"


def main(out: Path) -> None:
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

    import mrenvs

    report = {"mrenvs": mrenvs.__file__, "tasks": list(mrenvs.TASKS), "module": mrenvs.TASK_MODULES[TASK],
              "gym_ids": [g for g in gymnasium.registry if g.startswith("mrenvs/Consensus")]}
    # the official checkers, through the catalogue and the registered id
    for cfg in mrenvs.task_entry(TASK).test_configs:
        parallel_api_test(mrenvs.parallel_env(TASK, **cfg), num_cycles=100)
        parallel_seed_test(functools.partial(mrenvs.parallel_env, TASK, **cfg), num_cycles=30)
        api_test(mrenvs.aec_env(TASK, **cfg), num_cycles=30)
    for gym_id in mrenvs.task_entry(TASK).gym_ids:  # team, ego, residual, ego residual
        env = gymnasium.make(gym_id)
        check_env(env.unwrapped)
        env.close()
    report["checkers"] = "passed"

    # the benchmark (the expert the versioned module names, and the reference policies)
    from agents.evaluation import benchmark

    benchmark.main(["--tasks", TASK, "--policies", "expert,zero,random", "--episodes", "2",
                    "--out", str(out / "benchmark"), "--no-plots"])
    # the stress suite: the conditions derived from the task's declarations
    import mrenvs.stress as stress
    from agents.evaluation import stress as stress_cli

    report["conditions"] = [c.name for c in stress.conditions(TASK)]
    report["score"] = stress.score(TASK).description
    stress_cli.main(["--tasks", TASK, "--policies", "expert,zero", "--episodes", "1", "--max-cycles", "40",
                     "--out", str(out / "stress"), "--no-plots"])

    # the docs: the card generated into the page (the generator run on the copy's pages)
    import docs.gen_tables as gen

    gen.PAGES = Path("docs/tasks").resolve()
    report["gen_tables"] = gen.main([])
    report["gen_tables_check"] = gen.main(["--check"])
    sys.path.insert(0, str(Path(gen.__file__).parent))
    import task_pages_hook

    nav = task_pages_hook.with_every_task_page([{"Environments": []}], ["tasks/consensus.md"])
    report["nav"] = nav[0]["Environments"]

    # training, rl-zoo3 and BenchMARL defaults
    from agents.training.train import build_config, parse_args

    config = build_config(parse_args(["--task", TASK, "--algo", "ppo", "--out", str(out / "run")]))
    report["training"] = {"env": config["env"], "num_envs": config["num_envs"],
                          "learning_rate": config["algo_kwargs"]["learning_rate"]}
    from mrenvs.rl_zoo3 import load

    report["rl_zoo3"] = {algo: load(algo).get("mrenvs/Consensus-v0") for algo in ("ppo", "sac")}
    (out / "report.json").write_text(json.dumps(report, default=str))


def benchmarl(out: Path) -> None:
    """The task in BenchMARL, by Python and by Hydra's composition (the command line's), without a
    task file: its benchmark configuration, overridable like a built-in task's."""
    import warnings

    from benchmarl.environments import task_config_registry
    from benchmarl.hydra_config import load_task_config_from_hydra
    from hydra import compose, initialize_config_dir

    import mrenvs.integrations.benchmarl as integration

    report = {"file": integration.task_yaml(TASK).is_file(),
              "python": task_config_registry[f"mrenvs/{TASK}"].get_from_yaml().config}
    with initialize_config_dir(version_base=None, config_dir=str(integration.CONF_DIR)):
        overrides = ["algorithm=mappo", f"task=mrenvs/{TASK}", "task.n_agents=5"]
        cfg = compose(config_name="config", overrides=overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        task = load_task_config_from_hydra(cfg.task, f"mrenvs/{TASK}")
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    report.update(hydra=task.config, batch=list(env.batch_size), max_steps=task.max_steps(env))
    (out / "benchmarl.json").write_text(json.dumps(report))


if __name__ == "__main__":
    out_dir = Path(sys.argv[1])
    out_dir.mkdir(parents=True, exist_ok=True)
    benchmarl(out_dir) if sys.argv[2:] == ["benchmarl"] else main(out_dir)
