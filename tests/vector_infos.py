"""One comparison of Gymnasium vector infos, shared by the tests that put native and sync
vector envs (or a merge and Gymnasium's ``_add_info``) side by side."""

from __future__ import annotations

import numpy as np


def assert_same_infos(native: dict, sync: dict) -> None:
    """Same keys in the same order, dtypes, shapes and values (NaN equal to NaN), recursively.

    A summary's ``None`` that Gymnasium's merge turned into NaN is read back as ``None`` on
    the sync side (the native vector env keeps it as ``None``)."""
    from mrenvs.faces.infos import SUMMARY_KEY, nan_as_none

    if isinstance(sync.get(SUMMARY_KEY), dict):
        sync = {**sync, SUMMARY_KEY: nan_as_none(dict(sync[SUMMARY_KEY]))}
    assert list(native) == list(sync)
    for key, value in native.items():
        other = sync[key]
        if isinstance(value, dict):
            assert isinstance(other, dict), key
            assert_same_infos(value, other)
            continue
        assert value.dtype == other.dtype and value.shape == other.shape, key
        if value.dtype == object:
            assert [repr(v) for v in value] == [repr(v) for v in other], key
        else:
            np.testing.assert_array_equal(value, other, err_msg=key)
