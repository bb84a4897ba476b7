"""The interactive viewer: headless runs, keys that do one thing, the keys legend,
pause and single step, real-time pacing with the achieved speed, the screenshot."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

import mrenvs
from mrenvs.apps import play


def test_viewer_headless_target_enclosing(tmp_path):
    viewer = play.Viewer("target_enclosing", policy="expert")
    before = viewer.task.x["pose"][0].copy()
    frames = play.run_headless(viewer, 6, play.parse_keys("p@1,d@2,c@3,2@4"), str(tmp_path / "v.gif"))
    assert len(frames) == 6 and frames[0].dtype == np.uint8 and frames[0].shape[2] == 3
    assert any(m.startswith("pushed") for m in viewer.messages)
    assert any("does not support" in m for m in viewer.messages)
    assert viewer.policy_name == "zero"
    assert not np.array_equal(before, viewer.task.x["pose"][0])
    assert (tmp_path / "v.gif").stat().st_size > 1000


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_viewer_starts_for_every_task(task):
    viewer = play.Viewer(task, policy="expert", steps_per_frame=2)
    frames = play.run_headless(viewer, 2, {}, None)
    assert frames[-1].ndim == 3 and frames[-1].std() > 1


def _viewer_keys() -> set[str]:
    return (set(play.POLICY_KEYS) | {"4"} | set(play.PERTURB_KEYS) | set(play.PAUSE_KEYS)
            | {play.STEP_KEY, play.RESET_KEY, play.QUIT_KEY} | set(play.FASTER_KEYS) | set(play.SLOWER_KEYS))


def test_matplotlibs_default_keys_are_switched_off_in_the_window():
    """``p`` would also toggle matplotlib's pan mode, ``c`` go back, ``r`` go home, ``q``
    close the window: the viewer's window disconnects matplotlib's key handler, so only
    the viewer's handler sees the keys."""
    import matplotlib.pyplot as plt
    from matplotlib.backend_bases import KeyEvent

    defaults = {k for name, keys in matplotlib.rcParams.items() if name.startswith("keymap.")
                for k in keys}
    assert {"p", "c", "r", "q"} <= defaults & _viewer_keys()  # the collisions the issue names
    fig = plt.figure()
    try:
        handler = fig.canvas.manager.key_press_handler_id
        assert handler in fig.canvas.callbacks.callbacks["key_press_event"]
        play.disable_matplotlib_keys(fig)
        assert handler not in fig.canvas.callbacks.callbacks["key_press_event"]
        seen = []
        fig.canvas.mpl_connect("key_press_event", lambda ev: seen.append(ev.key))
        for key in ("p", "r", "q"):
            fig.canvas.callbacks.process("key_press_event", KeyEvent("key_press_event", fig.canvas, key))
        assert seen == ["p", "r", "q"] and plt.fignum_exists(fig.number)  # 'q' did not close it
    finally:
        plt.close(fig)


def test_the_keys_legend_lists_every_key_and_is_on_the_figure(tmp_path):
    legend = play.legend_text()
    for key in ("1", "2", "3", "4", "p", "d", "c", "space", "n", "+", "-", "r", "q"):
        assert any(key in k.split() or key == k for k, _ in play.KEY_LEGEND), key
    viewer = play.Viewer("leader_following", policy="zero")
    path = play.screenshot(viewer, str(tmp_path / "viewer.png"))
    assert (tmp_path / "viewer.png").stat().st_size > 10_000
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    view = play.ViewerFigure(fig, viewer)
    texts = [t.get_text() for t in fig.texts]
    assert legend in texts and any("speed" in t and "target 1x" in t for t in texts)
    view.update(0.98)
    assert "speed 0.98x" in view.status.get_text()
    assert path.endswith("viewer.png")


def test_pause_and_single_step():
    viewer = play.Viewer("target_enclosing", policy="expert", steps_per_frame=3)
    dt = viewer.task.step_dt
    assert viewer.advance() == 3 and viewer.sim_time == pytest.approx(3 * dt)
    viewer.key(" ")
    assert viewer.paused and viewer.advance() == 0 and viewer.sim_time == pytest.approx(3 * dt)
    viewer.key("n")
    assert viewer.advance() == 1 and viewer.sim_time == pytest.approx(4 * dt)
    assert viewer.advance() == 0  # one step per press
    viewer.key("space")  # matplotlib's name for the space bar
    assert not viewer.paused and viewer.advance() == 3
    viewer.key("+")
    assert viewer.speed == 2.0
    viewer.key("-")
    viewer.key("-")
    assert viewer.speed == 0.5
    viewer.key("q")
    assert viewer.quit


@pytest.mark.parametrize("speed", [1.0, 2.0, 0.5])
def test_pacing_keeps_the_simulation_on_the_wall_clock(speed):
    """Each frame takes the steps the clock owes; the achieved factor is measured."""
    step_dt = 0.05
    pacer = play.Pacer(step_dt)
    sim, wall, achieved = 0.0, 0.0, None
    for _ in range(200):  # 30 frames per second of wall clock
        sim += pacer.steps(speed, wall) * step_dt
        achieved = pacer.record(wall, sim)
        wall += 1 / 30
    assert achieved == pytest.approx(speed, rel=0.05)
    assert sim == pytest.approx(speed * wall, abs=2 * step_dt + speed / 30)
    pacer.pause()
    assert pacer.steps(speed, wall + 100.0) == 0  # the time spent paused is not owed


def test_a_speed_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="speed"):
        play.Viewer("target_enclosing", speed=0)


def test_the_command_line_writes_frames_and_the_windows_picture_headless(tmp_path, capsys):
    png = tmp_path / "view.png"
    play.main(["leader_following", "--headless", "--frames", "3", "--keys", "n@1, @0",
               "--out", str(tmp_path / "run.gif"), "--screenshot", str(png)])
    assert png.read_bytes()[:4] == b"\x89PNG" and (tmp_path / "run.gif").is_file()
    assert "paused (n: one step)" in capsys.readouterr().out


def test_policies_by_spec_come_from_the_library_and_the_installed_loader(monkeypatch):
    """make_policy builds the reference policies itself (the expert through the expert
    registry, with options) and hands a learned spec to the loader of the entry-point group
    mrenvs.policy_specs (agents' own); without a loader a learned spec is refused by name."""
    from importlib import metadata

    import numpy as np

    from baselines import EXPERTS
    from mrenvs.core.sim import BatchedSim
    from mrenvs.faces import policies
    from mrenvs.faces.parallel import public_info

    task_cls = mrenvs.task_module("target_enclosing").Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(), num_envs=2)
    public = public_info(sim.task)
    obs = sim.reset(seed=0)
    assert isinstance(policies.make_policy("expert", public, 2), EXPERTS["target_enclosing"])
    assert not policies.make_policy("zero", public, 2).act(obs).any()
    a, b = (policies.make_policy("random", public, 2, seed=3).act(obs) for _ in range(2))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="expert:KEY=VALUE"):
        policies.make_policy("expert:oops", public, 2)
    [loader] = metadata.entry_points(group=policies.POLICY_SPEC_GROUP)
    assert loader.value == "agents.policies.specs:make_batch_policy"
    zoo_policy = policies.make_policy("zoo:target_enclosing/ppo_shared/seed_0", public, 2)
    assert zoo_policy.act(obs).shape == (2, 6, 2)
    monkeypatch.setattr(policies.metadata, "entry_points", lambda group: [])
    with pytest.raises(ValueError, match="no loader of learned policies is installed"):
        policies.make_policy("ppo:runs/x", public, 2)
