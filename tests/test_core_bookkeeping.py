"""The core's named layouts, episode statistics and time: each against a plain reading."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrenvs.core.config import ConfigError, TaskConfig
from mrenvs.core.integrator import integrate
from mrenvs.core.layout import Layout
from mrenvs.core.stats import (
    Count,
    EpisodeStats,
    Ever,
    FirstTime,
    Integral,
    Last,
    Maximum,
    Minimum,
    SettlingTime,
    ValueAt,
    WindowMean,
)

# ---- layouts -----------------------------------------------------------------------


def test_layout_views_write_through_and_name_columns():
    lay = Layout(("distance", 1), ("bearing", 2), ("held", 2))
    assert lay.width == 5 and lay.names == ("distance", "bearing", "held")
    buf = np.zeros((3, 4, lay.width))
    f = lay.bind(buf)
    f.bearing[:] = 2.0
    f.distance = 7.0  # attribute assignment writes into the buffer
    assert np.all(buf[..., 1:3] == 2.0) and np.all(buf[..., 0] == 7.0) and np.all(buf[..., 3:] == 0)
    assert lay.get(buf, "distance").shape == (3, 4) and lay.get(buf, "held").shape == (3, 4, 2)
    assert lay.column("distance") == 0 and lay.slice("held") == slice(3, 5)
    assert lay.describe() == [("distance", "0"), ("bearing", "1:3"), ("held", "3:5")]
    low, high = lay.bounds(distance=(0, 10), bearing=(-1, 1), held=(-2, 2))
    assert low.tolist() == [0, -1, -1, -2, -2] and high.tolist() == [10, 1, 1, 2, 2]


def test_layout_refuses_bad_fields_with_the_name():
    with pytest.raises(ValueError, match="appears twice"):
        Layout(("a", 1), ("a", 2))
    with pytest.raises(ValueError, match="'b'.*width"):
        Layout(("a", 1), ("b", 0))
    with pytest.raises(KeyError, match="no field 'c'"):
        Layout(("a", 1)).slice("c")
    with pytest.raises(AttributeError, match="no field 'c'"):
        getattr(Layout(("a", 1)).zeros(2), "c")  # noqa: B009
    with pytest.raises(ValueError, match="columns"):
        Layout(("a", 2)).bind(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="missing fields"):
        Layout(("a", 1), ("b", 1)).bounds(a=(0, 1))


def test_bound_fields_survive_copy_and_pickle_as_views_of_their_own_buffer():
    f = Layout(("a", 1), ("b", 2)).zeros(4)
    for twin in (copy.deepcopy(f), pickle.loads(pickle.dumps(f))):
        twin.b[:] = 3.0  # writes the twin's buffer, not the original's
        assert np.all(twin.array[:, 1:] == 3.0) and np.all(f.array == 0.0)


# ---- episode statistics against plain loops ----------------------------------------


def _plain_stats(values: np.ndarray, times: np.ndarray, dt: float, threshold: float):
    """The statistics of one env's series, the way a textbook would write them."""
    above = [t for v, t in zip(values, times) if v >= threshold]
    hits = [t for v, t in zip(values, times) if v > threshold]
    settled = values[-1] < threshold
    return {
        "min": min(values), "max": max(values), "integral": sum(v * dt for v in values),
        "count": sum(v > threshold for v in values), "ever": any(v > threshold for v in values),
        "last": values[-1], "first": hits[0] if hits else math.nan,
        "settle": (above[-1] if above else 0.0) if settled else math.nan,
        "rms3": math.sqrt(sum(v * v for v in values[-3:]) / min(3, len(values))),
    }


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=1, max_size=12), st.integers(1, 4))
def test_statistics_equal_their_plain_definitions(series, num_envs):
    dt = 0.1
    stats = EpisodeStats(num_envs, dt, min=Minimum(), max=Maximum(), integral=Integral(),
                         count=Count(), ever=Ever(), last=Last(), first=FirstTime(),
                         settle=SettlingTime(1.0), rms3=WindowMean(3, square=True))
    values = np.asarray(series)
    times = dt * np.arange(1, len(values) + 1)
    for v, t in zip(values, times):
        row = np.full(num_envs, v) + np.arange(num_envs)  # env i sees the series shifted by i
        stats.update(np.full(num_envs, t), min=row, max=row, integral=row, count=row > 1.0,
                     ever=row > 1.0, last=row, first=row > 1.0, settle=row, rms3=row)
    for i, summary in enumerate(stats.summaries(np.arange(num_envs))):
        want = _plain_stats(values + i, times, dt, 1.0)
        for name, expected in want.items():
            got = summary[name]
            if isinstance(expected, float) and math.isnan(expected):
                assert got is None, name  # "never" is reported as None
            elif isinstance(expected, float):
                assert got == pytest.approx(expected, rel=1e-12, abs=1e-12), name
            else:
                assert got == expected, name


def test_freeze_keeps_failed_rows_and_reset_restarts_them():
    stats = EpisodeStats(3, 0.5, peak=Maximum(), steps=Count())
    t = np.zeros(3)
    stats.update(t, peak=np.array([1.0, 2.0, 3.0]), steps=np.ones(3, bool))
    stats.freeze(np.array([False, True, False]))  # env 1 failed
    stats.update(t, peak=np.array([5.0, 9.0, 0.0]), steps=np.ones(3, bool))
    assert stats["peak"].tolist() == [5.0, 2.0, 3.0] and stats["steps"].tolist() == [2, 1, 2]
    stats.reset(np.array([1]))
    stats.update(t, peak=np.array([0.0, 4.0, 0.0]), steps=np.ones(3, bool))
    assert stats["peak"].tolist() == [5.0, 4.0, 3.0] and stats["steps"].tolist() == [3, 1, 3]


def test_rows_mask_and_value_at_report_times():
    stats = EpisodeStats(2, 0.1, at=ValueAt([0.2, 0.4], shape=(2,)))
    for k in range(1, 6):
        t = np.full(2, 0.1 * k)
        stats.update(t, rows=np.array([True, k != 4]), at=np.full((2, 2), float(k)))
    at = stats["at"]
    assert at.shape == (2, 2, 2)
    assert at[0].tolist() == [[2.0, 4.0], [2.0, 4.0]]
    assert at[1, :, 0].tolist() == [2.0, 2.0] and np.isnan(at[1, :, 1]).all()  # masked at 0.4


def test_unknown_statistic_is_named():
    stats = EpisodeStats(1, 0.1, peak=Maximum())
    with pytest.raises(KeyError, match="no statistic 'peek'"):
        stats.update(np.zeros(1), peek=np.zeros(1))
    with pytest.raises(TypeError, match="not a Statistic"):
        EpisodeStats(1, 0.1, peak=max)


# ---- time: action repeat and the staged RK4 grid --------------------------------------


def test_action_repeat_is_validated_and_sets_the_env_step():
    cfg = TaskConfig(dt=0.01, action_repeat=5)
    assert cfg.step_dt == pytest.approx(0.05)
    for bad in (0, 1.5, True):
        with pytest.raises(ConfigError, match="action_repeat"):
            TaskConfig(action_repeat=bad)


def test_staged_integration_visits_the_half_step_grid():
    seen = []

    def f(t, x, stage):
        seen.append((float(t[0]), stage))
        return {"y": np.ones_like(x["y"])}

    out = integrate(f, np.zeros(1), {"y": np.zeros(1)}, dt=0.2, substeps=2, staged=True)
    assert out["y"][0] == pytest.approx(0.2)
    assert [s for _, s in seen] == [0, 1, 1, 2, 2, 3, 3, 4]
    assert [t for t, _ in seen] == pytest.approx([0, 0.05, 0.05, 0.1, 0.1, 0.15, 0.15, 0.2])
