"""SB3 learns on the Gymnasium faces and, parameter-shared, over the parallel env.

A learning check, not a benchmark: a few thousand steps must run and move the
policy (its parameters change and the evaluation return is finite).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mrenvs  # noqa: F401  (registers the Gymnasium ids)
from mrenvs.faces.infos import SUMMARY_KEY
from mrenvs.recording import vector_summaries

sb3 = pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")


def _params(model):
    return torch.cat([p.detach().flatten().clone() for p in model.policy.parameters()])


@pytest.mark.parametrize("gym_id", ["mrenvs/TargetEnclosing-v0", "mrenvs/TargetEnclosingEgo-v0"])
def test_ppo_learns_on_gymnasium_ids(gym_id):
    torch.set_num_threads(1)
    env = gymnasium.make(gym_id, max_cycles=200)
    model = sb3.PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2, seed=0, verbose=0)
    before = _params(model)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    # SB3's Monitor records every finished episode under "episode", beside the task's summary
    assert len(model.ep_info_buffer) >= 10 and {"r", "l"} <= set(model.ep_info_buffer[0])
    assert not torch.allclose(before, _params(model))
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))


def test_parameter_shared_ppo_over_parallel_env():
    from mrenvs.sb3 import SharedPolicyVecEnv

    torch.set_num_threads(1)
    venv = SharedPolicyVecEnv("target_enclosing", num_envs=4, max_cycles=100)
    assert venv.num_envs == 4 * 6
    model = sb3.PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=2, seed=0, verbose=0)
    before = _params(model)
    model.learn(total_timesteps=4 * 6 * 128 * 2)
    assert model.num_timesteps >= 6144
    assert not torch.allclose(before, _params(model))


def test_shared_vec_env_matches_parallel_env_rows():
    """Rows of the shared-policy vec env are the parallel env's agents, env by env."""
    from mrenvs.sb3 import SharedPolicyVecEnv

    venv = SharedPolicyVecEnv("target_enclosing", num_envs=2, scenario="random", max_cycles=5)
    venv.seed(3)
    obs = venv.reset()
    for e in range(2):
        par = mrenvs.parallel_env("target_enclosing", scenario="random", max_cycles=5)
        pobs, _ = par.reset(seed=3 + e * 6)
        np.testing.assert_array_equal(obs[e * 6:(e + 1) * 6], np.stack(list(pobs.values())))
    for _ in range(5):
        obs, rew, dones, infos = venv.step(np.zeros((12, 2), np.float32))
    assert dones.all() and "terminal_observation" in infos[0] and SUMMARY_KEY in infos[-1]


def test_gymnasium_episode_statistics_beside_the_summary():
    """Gymnasium's RecordEpisodeStatistics (single and vector) owns ``info["episode"]``; the
    task's summary sits beside it under ``episode_summary``, for both vectorization modes."""
    from gymnasium.wrappers import RecordEpisodeStatistics
    from gymnasium.wrappers.vector import RecordEpisodeStatistics as VectorRecordEpisodeStatistics

    env = RecordEpisodeStatistics(gymnasium.make("mrenvs/TargetEnclosing-v0", max_cycles=5))
    env.reset(seed=0)
    for _ in range(5):
        *_, term, trunc, info = env.step(env.action_space.sample())
    assert trunc and info["episode"]["l"] == 5 and info[SUMMARY_KEY]["time"] > 0
    for mode in ("vector_entry_point", "sync"):
        venv = VectorRecordEpisodeStatistics(gymnasium.make_vec(
            "mrenvs/TargetEnclosing-v0", num_envs=2, vectorization_mode=mode, max_cycles=5))
        venv.reset(seed=0)
        for _ in range(5):
            *_, trunc, info = venv.step(venv.action_space.sample())
        assert trunc.all() and info["_episode"].all() and np.all(info["episode"]["l"] == 5), mode
        assert sorted(vector_summaries(info)) == [0, 1], mode
        venv.close()


def test_supersuit_vec_env_trains_sb3_ppo_across_episode_ends():
    """SuperSuit's PettingZoo-to-SB3 conversion takes ``infos[agent]["episode"]`` for SB3's
    Monitor record; the task's summary must not be there (it was: ``KeyError: 'r'``)."""
    ss = pytest.importorskip("supersuit")
    torch.set_num_threads(1)
    venv = ss.pettingzoo_env_to_vec_env_v1(mrenvs.parallel_env("target_enclosing", max_cycles=32))
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    torch.manual_seed(0)  # not PPO(seed=): SuperSuit's ConcatVecEnv has no seed() for SB3 to call
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=1, verbose=0)
    model.learn(total_timesteps=6 * 64 * 2)  # several episode ends of every agent
    assert model.num_timesteps >= 6 * 64 * 2


def test_recurrent_ppo_trains_through_train_py_and_keeps_memory(tmp_path):
    """``train.py --algo recurrent_ppo``: sb3-contrib's LSTM policy, parameter-shared over the
    batched core's rows, trains a few rollouts, saves a checkpoint the benchmark loads, and
    the loaded policy's actions depend on the past (its hidden state), not only on the
    current observation."""
    pytest.importorskip("sb3_contrib")
    from agents.evaluation.benchmark import evaluate
    from agents.training.train import main as train_main

    run = tmp_path / "rppo"
    train_main(["--task", "target_enclosing", "--algo", "recurrent_ppo", "--timesteps", "1000",
                "--num-envs", "2", "--hp", "n_steps=64", "--hp", "batch_size=128",
                "--env", "max_cycles=60", "--eval-every", "768", "--eval-episodes", "1",
                "--checkpoint-every", "768", "--out", str(run)])
    assert (run / "checkpoints" / "latest.zip").exists()
    res = evaluate("target_enclosing", f"recurrent_ppo:{run}", [0, 1], config={"max_cycles": 60})
    assert len(res.summaries) == 2 and np.isfinite(res.summaries[0]["radius_error_max"])

    from agents.policies.sb3_policy import load_batch_policy
    from mrenvs.core.sim import BatchedSim
    from mrenvs.faces.parallel import public_info

    task_cls = mrenvs.task_module("target_enclosing").Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(max_cycles=60), num_envs=1)
    policy = load_batch_policy(f"recurrent_ppo:{run}", public_info(sim.task), 1)
    assert policy.recurrent
    obs = sim.reset(seed=[0])
    first = policy.act(obs)
    for _ in range(5):
        policy.act(obs)
    later = policy.act(obs)          # the same observation after a history: another hidden state
    policy.reset()
    again = policy.act(obs)          # reset: back to the zero state
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, later)
