"""The migration verdict counts net LB T1s: a T1 and its flip-back cancel (synthetic runs)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from compare.analysis import measure_window, net_t1s

from .test_analysis import _run


def _with_undoes(run, undoes):
    events = run.t1_events.copy()
    events["undoes"] = undoes
    events["flip_back"] = np.asarray(undoes) >= 0
    run.t1_events = events
    return run


def test_net_t1s_cancel_pairs_in_time_order():
    table = pd.DataFrame({"undoes": [-1, 0, 1, 2, -1, -1, 5]})
    # 0-1 cancel; 2 undoes 1 (already cancelled) and stays; 3 undoes 2: they cancel; 4 stands;
    # 6 undoes 5.
    assert net_t1s(table).tolist() == [False, False, False, False, True, False, False]
    # A Potts table has no undoes column: every row is a net change.
    assert net_t1s(pd.DataFrame({"time": [1.0, 2.0]})).tolist() == [True, True]
    with pytest.raises(ValueError, match="earlier row"):
        net_t1s(pd.DataFrame({"undoes": [1, -1]}))


def test_chattering_lb_t1s_do_not_make_migration():
    time = np.linspace(0, 100, 1001)
    v0 = 0.1
    lb_x = 1.3 * v0 * time  # the LB moves ahead: displacement alone would say migrating
    chatter = _with_undoes(_run(lb_x, time, v0, lb_t1_times=(30, 30.01, 70, 70.01)), [-1, 0, -1, 2])
    stats = measure_window(chatter, transient=20)
    assert (stats.t1_lb_in_window, stats.t1_lb_in_window_raw) == (0, 4)
    assert (stats.t1_in_window, stats.t1_in_window_raw) == (0, 4)
    assert not stats.migrating
    # Two T1s that stay done are recurring LB T1s: migrating.
    kept = _with_undoes(_run(lb_x, time, v0, lb_t1_times=(30, 30.01, 70, 80)), [-1, 0, -1, -1])
    stats = measure_window(kept, transient=20)
    assert (stats.t1_lb_in_window, stats.t1_lb_in_window_raw) == (2, 4)
    assert stats.migrating
