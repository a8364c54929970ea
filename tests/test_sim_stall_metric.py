"""commanded_stall_s: a standstill counts only while the operator keeps commanding motion."""

from __future__ import annotations

import numpy as np

from bsc_qp.sim.metrics import longest_stall_s


def test_only_windows_with_commanded_motion_count() -> None:
    t = np.arange(0.0, 20.0, 0.05)
    x = np.where(t < 5.0, 0.3 * t, 1.5)  # drives 5 s, then stands still for 15 s
    x = np.where(t >= 15.0, 1.5 + 0.3 * (t - 15.0), x)  # and drives again from t = 15 s
    y = np.zeros_like(t)
    op_v = np.where((t >= 5.0) & (t < 10.0), 0.5, 0.0)  # asks to move during the first 5 s of it
    op_v[t >= 15.0] = 0.3
    assert longest_stall_s(t, x, y) > 9.5
    commanded = longest_stall_s(t, x, y, commanded_v=op_v)
    # the 5 s the operator asked for motion, plus the windows whose mean command still reaches the
    # threshold; not the operator's own 5 s pause after it
    assert 5.0 < commanded < 8.0 < longest_stall_s(t, x, y)
    assert longest_stall_s(t, x, y, commanded_v=np.zeros_like(t)) == 0.0
    with_gaps = op_v.copy()
    with_gaps[(t >= 5.0) & (t < 10.0)] = np.nan  # no command received: counts as 0
    assert longest_stall_s(t, x, y, commanded_v=with_gaps) == 0.0
    back_and_forth = np.where(((t * 2).astype(int) % 2 == 0), 0.5, -0.5)  # +-0.5 m/s: mean ~0
    assert longest_stall_s(t, x, y, commanded_v=back_and_forth) == 0.0
