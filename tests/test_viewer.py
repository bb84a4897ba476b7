"""The interactive viewer starts headless, switches policies and perturbs the system."""

from __future__ import annotations

import numpy as np
import pytest

import mrenvs
from mrenvs import play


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
