"""The flown-controls log of sim_jsbsim round-trips, and its plot is drawn."""
import math

import numpy as np
import pytest

from bcbs_ros.sim.controls_log import ControlsLogWriter, read_controls_log


def test_controls_log_round_trips_with_nan_where_no_feedforward(tmp_path):
    path = tmp_path / "controls_uav1.csv"
    log = ControlsLogWriter(path)
    log.write(1.5, (300.0, 0.1, -0.2), None)
    log.write(1.6, (310.25, 0.11, -0.21), (305.0, 0.105, -0.2))
    log.close()
    trace = read_controls_log(path)
    np.testing.assert_array_equal(trace.t_s, [1.5, 1.6])
    np.testing.assert_array_equal(trace.flown, [[300.0, 0.1, -0.2], [310.25, 0.11, -0.21]])
    assert all(math.isnan(x) for x in trace.feedforward[0])
    np.testing.assert_array_equal(trace.feedforward[1], [305.0, 0.105, -0.2])


def test_a_file_of_another_layout_is_refused_naming_it(tmp_path):
    path = tmp_path / "other.csv"
    path.write_text("t,x\n0,1\n")
    with pytest.raises(ValueError, match="not a controls log"):
        read_controls_log(path)


def test_flown_controls_plot_is_written(tmp_path):
    pytest.importorskip("matplotlib")
    from bcbs_ros.plot import plot_flown_controls
    t = np.linspace(0.0, 10.0, 50)
    ff = np.stack([300.0 + 0 * t, 0.1 + 0 * t, 0.2 * np.sin(t)], axis=1)
    trace = type("Trace", (), {"t_s": t, "flown": ff + 0.01, "feedforward": ff})
    out = plot_flown_controls({"uav1": trace}, tmp_path / "controls.png")
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
