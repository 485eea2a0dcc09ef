"""The Epoch view of a MeasurementTable: one epoch's records, every per-record field sliced alike."""

from __future__ import annotations

import dataclasses

import numpy as np

from skyfactor.gnss.epoch import Epoch

from ..estimation.test_wls import GOOD, make_table


def test_epoch_view_slices_every_record_field():
    table = make_table([GOOD, GOOD[:4], GOOD])
    views = list(table)
    assert [v.index for v in views] == [0, 1, 2] and [v.n_sats for v in views] == [6, 4, 6]
    e1 = views[1]
    assert isinstance(e1, Epoch) and e1.tow_s == 1001.0 and e1.week == 2061
    record_fields = {f.name for f in dataclasses.fields(Epoch)} - {"index", "week", "tow_s", "flag"}
    for name in record_fields:
        np.testing.assert_array_equal(getattr(e1, name), getattr(table, name)[6:10])
    np.testing.assert_allclose(e1.pr_corr_m, table.pr_corr_m[6:10])
