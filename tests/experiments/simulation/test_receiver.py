"""Receiver behaviours of real recordings ([receiver]): rates with late epochs, stamps off the second, ms clock
jumps, C/N0 resolution; and a 5 Hz and a clock-jump recording through every method of ``skyfactor run``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skyfactor.experiments.simulation import Simulator, parse_scene
from skyfactor.experiments.simulation.gnss_sim import CLOCK_JUMP_S
from skyfactor.experiments.simulation.scene import ReceiverBehaviour, Scene
from skyfactor.gnss.constants import C_MPS


def _scene(receiver: dict[str, Any], gnss: dict[str, Any] | None = None, epochs: int = 6) -> Scene:
    data: dict[str, Any] = {
        "scene": {
            "name": "rx",
            "street_azimuth_deg": 300.0,
            "epochs": epochs,
            "start_utc": "2019-07-12T03:10:00",
        },
        "layout": {"street_width_m": 30.0, "left_height_m": [50.0, 110.0], "right_height_m": [45.0, 100.0]},
        "receiver": receiver,
        "gnss": gnss or {},
        "camera": {"size_px": 96},
        "lidar": {"azimuth_resolution_deg": 4.0},
    }
    return parse_scene(data, "test:rx")


def test_5hz_with_late_epochs_and_stamps_off_the_second() -> None:
    scene = _scene(
        {"rate_hz": 5.0, "late_epoch_probability": 0.4, "stamp_offset_s": [-0.003, -0.002]}, epochs=30
    )
    rec = Simulator(scene, seed=4).run_gnss()
    steps = np.round(np.diff(rec.tow_s), 9)
    assert set(steps.tolist()) == {0.2, 0.3}  # 0.2 s, and some 0.1 s late
    frac = rec.tow_s - np.round(rec.tow_s * 10) / 10
    assert np.all((frac > -0.0031) & (frac < -0.0019))  # every stamp just before the 0.1 s mark
    received = rec.cn0_dbhz[rec.received]
    np.testing.assert_array_equal(received, np.round(received))  # integer C/N0 (u-blox RINEX)


def test_cn0_resolution_and_ideal_receiver() -> None:
    rec = Simulator(_scene({"cn0_resolution_dbhz": 0.25}), seed=4).run_gnss()
    cn0 = rec.cn0_dbhz[rec.received]
    np.testing.assert_allclose(cn0 * 4, np.round(cn0 * 4), atol=1e-9)
    assert np.any(cn0 != np.round(cn0))
    ideal = Simulator(_scene({}), seed=4).run_gnss()
    np.testing.assert_allclose(np.diff(ideal.tow_s), 1.0)
    assert np.all(ideal.tow_s == np.round(ideal.tow_s))


def test_millisecond_clock_jumps() -> None:
    """A free-running clock (50 us/s) reset by 1 ms whenever its bias passes 0.5 ms: the pseudoranges of every
    satellite jump by c * 1 ms (second difference over the jump), the Doppler does not, the bias stays
    within +-0.5 ms."""
    gnss = {"clock_bias_s": [4.0e-4, 4.1e-4], "clock_drift_sps": [5e-5, 5.1e-5]}
    rec = Simulator(_scene({"clock_jumps": True}, gnss, epochs=8), seed=2).run_gnss()
    jumps = np.flatnonzero(rec.clock_jump_s != 0.0)
    assert jumps.size == 1 and jumps[0] >= 2
    assert rec.clock_jump_s[jumps[0]] == -CLOCK_JUMP_S
    assert np.all(np.abs(rec.clock_bias_s) <= 0.5 * CLOCK_JUMP_S + 1e-12)
    k = int(jumps[0])

    def pr(epoch: int, sat: str) -> float:
        return float(rec.pr_m[(rec.epoch_index == epoch) & (rec.sat == sat)][0])

    def dop(epoch: int, sat: str) -> float:
        return float(rec.doppler_hz[(rec.epoch_index == epoch) & (rec.sat == sat)][0])

    seen = [set(rec.sat[rec.received & (rec.epoch_index == e)]) for e in (k - 2, k - 1, k)]
    sats = sorted(seen[0] & seen[1] & seen[2])
    assert sats
    for s in sats:
        second_diff = (pr(k, s) - pr(k - 1, s)) - (pr(k - 1, s) - pr(k - 2, s))
        assert second_diff == pytest.approx(-C_MPS * CLOCK_JUMP_S, abs=60.0)
        assert abs(dop(k, s) - dop(k - 1, s)) < 50.0  # Hz: no jump in the Doppler
    off = Simulator(_scene({}, gnss, epochs=8), seed=2).run_gnss()
    assert np.all(off.clock_jump_s == 0.0) and off.clock_bias_s[-1] > 0.5 * CLOCK_JUMP_S


def test_receiver_defaults_are_an_ideal_1hz_output() -> None:
    r = ReceiverBehaviour()
    assert (r.rate_hz, r.late_epoch_probability, r.stamp_offset_s, r.clock_jumps) == (
        1.0,
        0.0,
        (0.0, 0.0),
        False,
    )


@pytest.mark.parametrize(
    ("receiver", "gnss"),
    [
        ({"rate_hz": 5.0, "late_epoch_probability": 0.3, "stamp_offset_s": [-0.003, 0.001]}, {}),
        ({"clock_jumps": True}, {"clock_bias_s": [4.9e-4, 4.95e-4], "clock_drift_sps": [2e-5, 2.1e-5]}),
    ],
    ids=["5hz", "clock-jumps"],
)
def test_every_method_accounts_for_every_epoch(
    tmp_path: Path, receiver: dict[str, Any], gnss: dict[str, Any]
) -> None:
    from skyfactor.experiments.datasets import load_dataset
    from skyfactor.experiments.pipeline import RUN_METHODS, PipelineSettings, run_dataset
    from skyfactor.experiments.simulation import simulate

    scene = _scene(receiver, gnss, epochs=6)
    if receiver.get("rate_hz") == 5.0:
        scene = replace(
            scene, camera=replace(scene.camera, rate_hz=5.0), lidar=replace(scene.lidar, rate_hz=5.0)
        )
    sim = simulate(scene, tmp_path / "rec", seed=8)
    res = run_dataset(
        load_dataset(sim.files["dataset"]), PipelineSettings(methods=RUN_METHODS, progress=False)
    )
    assert res.metrics["epochs"] == 6
    for name, method in res.results.items():
        assert method.solution.n_epochs == 6, name
    assert int(res.has_truth.sum()) == 6  # every epoch matched its truth row
    assert np.isfinite(res.errors_enu_m["wls"]).all()
