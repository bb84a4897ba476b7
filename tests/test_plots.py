"""The benchmark's pictures (agents/reporting/plots.py) and the tasks' frames are readable.

Every main metric has a unit and a direction; zero and NaN values are labelled, not dropped;
small values stay visibly non-zero; policy colours are fixed; every written figure labels
its axes with units; frames are in metres, cropped to the scene, robots labelled as
the agents ("robot k" is robot_k, from 0).
Drawn on the Agg canvas from tiny data (no episode is simulated except one reset per task).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import mrenvs  # noqa: E402
from agents.evaluation.benchmark import Result, tabulate  # noqa: E402
from agents.reporting import plots  # noqa: E402
from mrenvs.core.metrics import Metric  # noqa: E402
from mrenvs.plotting import POLICY_COLORS, policy_color, policy_kind  # noqa: E402


def axes():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3), dpi=100)
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def cell(policy, mean, lo=None, hi=None, episodes=3, finite=3):
    return {"policy": policy, "mean": mean, "ci_low": mean if lo is None else lo,
            "ci_high": mean if hi is None else hi, "episodes": episodes, "finite": finite}


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_every_main_metric_has_a_unit_and_a_direction(task):
    """Every metric the benchmark and the stress suite show is declared beside its task."""
    import mrenvs.stress as stress

    entry = mrenvs.task_entry(task)
    for key in (*entry.main_metrics, entry.main_series, stress.score(task).metric):
        info = plots.metric_info(task, key)
        assert info is not None, f"{task}: {key} has no Metric in its TaskEntry.metrics"
        assert info.unit.strip() and info.direction in ("lower", "higher")
        assert plots.axis_label(task, key) == f"{key} [{info.unit}]"
        assert entry.metric(key) is info


def test_metric_declaration_is_checked():
    with pytest.raises(ValueError, match="direction"):
        Metric("x", "x", "m", direction="smaller")
    with pytest.raises(ValueError, match="binary"):
        Metric("x", "x", "m", on_failure="outcome")


def test_zero_and_nan_are_labelled_and_small_values_stay_visible():
    ax = axes()
    cells = [cell("expert", 1.4e-4, 1.0e-4, 2.0e-4), cell("zero", 0.0),
             cell("random", float("nan"), float("nan"), float("nan"), finite=0),
             cell("ppo:runs/x", 3.2, 2.9, 3.6)]
    plots.bar_panel(ax, "leader_following", "formation_error_max", cells)
    texts = [t.get_text() for t in ax.texts]  # the texts and the value annotations
    assert "n/a" in texts and "0" in texts and "0.00014" in texts and "3.2" in texts
    assert [t.get_text() for t in ax.get_xticklabels()] == ["expert", "zero", "random", "ppo:runs/x"]
    assert ax.get_yscale() == "log"  # 1.4e-4 next to 3.2
    ax.figure.canvas.draw()
    bars = [p for p in ax.patches if p.get_height() > 0]
    ends_px = [ax.transData.transform([(0, p.get_y()), (0, p.get_y() + p.get_height())])[:, 1] for p in bars]
    heights_px = [abs(top - foot) for foot, top in ends_px]
    assert len(bars) == 2 and min(heights_px) > 15, heights_px  # the expert's bar is visibly non-zero
    assert "[‖(m, m, rad)‖]" in ax.get_ylabel() and "lower is better" in ax.get_title()
    # the CI whiskers: one error bar per policy with an interval, spanning it
    from matplotlib.container import ErrorbarContainer

    whiskers = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert len(whiskers) == 2
    spans = sorted(tuple(np.round(seg[:, 1], 6)) for c in whiskers for seg in c.lines[2][0].get_segments())
    assert spans == [(1e-4, 2e-4), (2.9, 3.6)]


def test_partially_finite_means_say_so():
    ax = axes()
    plots.bar_panel(ax, "dislodging", "convergence_time", [cell("expert", 0.8, 0.6, 0.9, finite=2)])
    assert any("(2/3 finite)" in t.get_text() for t in ax.texts)


def test_policy_colours_are_fixed():
    from matplotlib.colors import to_hex

    assert policy_color("expert") == policy_color("expert:horizon=3") == POLICY_COLORS["expert"]
    assert policy_color("ppo:runs/a") == policy_color("ppo:runs/b/step_1000.zip") == POLICY_COLORS["ppo"]
    assert policy_kind("zoo:target_enclosing/sac/seed_2") == "sac"
    zoo = [f"zoo:target_enclosing/{m}" for m in ("ppo_shared", "ppo_residual", "recurrent_ppo_shared",
                                                 "mappo_shared", "ippo_shared", "masac_shared")]
    assert policy_color(zoo[0]) == POLICY_COLORS["ppo"] and policy_color(zoo[3]) == POLICY_COLORS["mappo"]
    assert len({policy_color(p) for p in [*zoo, "expert", "zero", "random"]}) == len(zoo) + 3
    assert len({policy_color(p) for p in ("expert", "zero", "random", "ppo:x", "sac:x")}) == 5
    # the bars take the policy's colour whatever the order
    for order in (["expert", "zero", "random"], ["random", "expert", "zero"]):
        ax = axes()
        cells = [cell(p, 1.0 + k) for k, p in enumerate(order)]
        plots.bar_panel(ax, "target_enclosing", "radius_error_max", cells)

        drawn = [to_hex(p.get_facecolor()) for p in ax.patches]
        assert drawn == [to_hex(policy_color(p)) for p in order]
    # a kind without an entry gets a colour that does not change between processes
    code = "from mrenvs.plotting import policy_color; print(policy_color('novel_method:x'))"
    seen = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env=dict(os.environ, PYTHONHASHSEED=str(seed))).stdout for seed in (1, 2)}
    assert len(seen) == 1


def fake_results(task: str) -> list[Result]:
    """Three policies on ``task``: the expert's series reaches 0, the zero policy's episode ends early."""
    keys = mrenvs.task_entry(task).main_metrics
    rng = np.random.default_rng(0)
    out = []
    for policy, scale in (("expert", 1e-4), ("zero", 0.0), ("random", 3.0)):
        summaries = [{key: (None if policy == "random" and i == 0 else scale * (1 + rng.random()))
                      for key in keys} for i in range(3)]
        end = 10.0 if policy != "zero" else 0.5
        t = np.linspace(0.0, end, 21)
        series = np.maximum(1.0 - t / 2, 0.0) if policy == "expert" else 0.5 + t
        out.append(Result(task, policy, summaries, series, t, 0.0))
    return out


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_every_written_figure_labels_its_axes_with_units(task, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    figures = {}
    save = Figure.savefig

    def keep(fig, path, *args, **kwargs):
        figures[Path(path).name] = fig
        return save(fig, path, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", keep)
    results = fake_results(task)
    paths = plots.write_plots(results, tmp_path, tabulate(results))
    assert {p.name for p in paths} == {f"{task}_bars.png", f"{task}_timeseries.png"}
    unit = re.compile(r"\[[^\]]+\]")
    for name, fig in figures.items():
        drawn = [ax for ax in fig.axes if ax.axison]
        assert drawn, name
        for ax in drawn:
            assert ax.get_xlabel() and unit.search(ax.get_ylabel()), (name, ax.get_ylabel())
            assert "is better" in ax.get_title(), (name, ax.get_title())
            assert "unit not in" not in ax.get_ylabel()
    bars = [ax for ax in figures[f"{task}_bars.png"].axes if ax.axison]
    assert len(bars) == len(mrenvs.task_entry(task).main_metrics)
    for ax in bars:  # the zero policy's bars read "0", none is left out
        assert "0" in [t.get_text() for t in ax.texts]
    series = [ax for ax in figures[f"{task}_timeseries.png"].axes if ax.axison]
    assert len(series) == 2  # the zero policy's episode ended before a tenth of the longest: a zoom panel
    assert series[0].get_yscale() == "symlog"  # the expert's series reaches 0 (after the zoomed span)
    assert "symlog axis: linear below" in series[0].get_title()
    for ax in series:
        labels = ax.get_legend_handles_labels()[1]
        assert "zero (ended at t = 0.5 s)" in " ".join(t.get_text() for t in ax.get_legend().get_texts())
        assert labels[:1] == ["expert"]
    ends = [line for line in series[0].lines if line.get_marker() in ("X", "o")]
    assert sorted(line.get_marker() for line in ends) == ["X", "o", "o"]  # a marker where each episode ended


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_frames_are_in_metres_cropped_and_robots_numbered_as_the_agents(task):
    from mrenvs.core.sim import BatchedSim

    task_cls = mrenvs.task_module(task).Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(**mrenvs.task_entry(task).benchmark_config), 1)
    sim.reset(seed=[0])
    ax = axes()
    sim.task.draw(ax, 0, None)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    assert ax.get_aspect() == 1.0
    # cropped: what is drawn (lines and patches: ax.dataLim) spans most of the frame's width or height
    drawn = ax.dataLim
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fill = min(drawn.width / (x1 - x0), drawn.height / (y1 - y0))
    assert fill > 0.4, f"{task}: the scene fills {fill:.0%} of the frame"
    # and the view is square, as the frame is: no band of whitespace above and below (equal aspect)
    assert 0.8 < (x1 - x0) / (y1 - y0) < 1.25
    legend = ax.get_legend()
    words = [t.get_text() for t in ax.texts] + ([t.get_text() for t in legend.get_texts()] if legend else [])
    numbers = sorted(int(m) for w in words for m in re.findall(r"robot (\d+)", w))
    assert numbers == list(range(len(numbers))) and numbers, (task, words)  # robot_k is "robot k"
    assert not any(re.search(r"\bagent\b|\barm_\d|\bf\d\b", w) for w in words), words


def test_expert_variants_keep_the_colour_and_get_their_own_line_style():
    from mrenvs.plotting import policy_linestyle

    variants = ["expert:post_T=hold", "expert:controller=pd_ct"]
    assert policy_linestyle("expert") == policy_linestyle("zoo:target_enclosing/ppo_shared") == "-"
    assert {policy_color(v) for v in variants} == {POLICY_COLORS["expert"]}
    styles = [policy_linestyle(v) for v in variants]
    assert "-" not in styles and styles[0] != styles[1]


def test_learning_curves_carry_the_expert_and_zero_levels(tmp_path, monkeypatch):
    """The learning curves are read against the fixed policies: the expert's and the zero
    policy's benchmark means are dashed horizontal lines on every panel of their metric."""
    import matplotlib.axes

    from agents.reporting import robust_plots

    scores = {"expert": {"m": np.array([[1.0, 3.0]])}, "zero": {"m": np.array([[10.0, 30.0]])},
              "random": {"m": np.array([[5.0, 5.0]])}, "broken": {"m": np.array([[np.nan, 1.0]])}}
    assert robust_plots.reference_levels(scores, "m") == {"expert": 2.0, "zero": 20.0}
    drawn = []
    real = matplotlib.axes.Axes.axhline

    def spy(self, y=0, *args, **kwargs):
        drawn.append((y, kwargs.get("label")))
        return real(self, y, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "axhline", spy)
    curve = {"steps": np.array([0, 10, 20]), "wall": np.ones((2, 3)),
             "values": np.array([[30.0, 8.0, 3.0], [25.0, 9.0, 4.0]])}
    path = robust_plots.plot_learning_curves("target_enclosing", {"m": {"zoo:t/ppo_shared": curve}},
                                             tmp_path / "learning.png", {"m": {"expert": 2.0, "zero": 20.0}})
    assert path.is_file()
    # two panels (vs steps and vs wall-clock), each with both levels
    assert sorted(drawn) == [(2.0, "expert (benchmark mean)")] * 2 + [(20.0, "zero (benchmark mean)")] * 2
