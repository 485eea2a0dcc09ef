"""The MEMS IMU error model (MTi-10 class) and the GNSS outage scene option of the simulator."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from skyfactor.errors import ConfigError
from skyfactor.experiments.simulation.imu import MICRO_G_MPS2, MTI10, MemsErrors, MemsImuModel, mems_errors

QUIET = replace(MTI10, vibration_accel_mps2=0.0, vibration_gyro_dps=0.0, road_accel_mps2_per_mps=0.0)


def _errors(model: MemsImuModel, seconds: float = 600.0, seed: int = 4, speed: float = 0.0) -> MemsErrors:
    t = np.arange(0.0, seconds, 0.01)
    return mems_errors(t, np.full(t.size, speed), model, np.random.default_rng(seed))


def test_white_noise_matches_the_datasheet_density() -> None:
    e = _errors(replace(QUIET, gyro_bias_stability_dph=0.0, accel_bias_stability_ug=0.0), 100.0)
    w_g = e.gyro_radps - e.gyro_bias_radps
    w_a = e.accel_mps2 - e.accel_bias_mps2
    # per-sample sigma = density * sqrt(100 Hz)
    assert np.std(w_g) == pytest.approx(math.radians(0.03) * 10.0, rel=0.02)
    assert np.std(w_a) == pytest.approx(80.0 * MICRO_G_MPS2 * 10.0, rel=0.02)


def test_turn_on_bias_is_constant_and_in_run_bias_has_the_stability_sigma() -> None:
    on = []
    for seed in range(20):
        e = _errors(QUIET, 200.0, seed)
        drift = e.gyro_bias_radps - e.gyro_bias_radps.mean(axis=0)
        on.append(e.gyro_bias_radps[0])
        assert np.max(np.abs(drift)) < 5.0 * math.radians(18.0 / 3600.0)  # the in-run part stays small
    # across recordings the bias is dominated by the turn-on sigma (0.2 deg/s per axis)
    assert np.std(np.array(on)) == pytest.approx(math.radians(0.2), rel=0.4)
    # the in-run part of the accelerometer bias: ~40 ug around the turn-on value (a 100 s Gauss-Markov)
    e = _errors(replace(QUIET, accel_turn_on_mps2=0.0), 5000.0, 1)
    assert np.std(e.accel_bias_mps2) == pytest.approx(40.0 * MICRO_G_MPS2, rel=0.3)


def test_vibration_averages_out_over_an_epoch() -> None:
    e = _errors(replace(MTI10, gyro_turn_on_dps=0.0, accel_turn_on_mps2=0.0), 60.0, 2, speed=10.0)
    vib = e.accel_mps2 - e.accel_bias_mps2
    assert np.std(vib[:, 2]) > 0.1  # engine line + road on the vertical axis, every sample
    per_s = vib.reshape(60, 100, 3).mean(axis=1)
    assert np.max(np.abs(per_s)) < 0.05  # a GNSS epoch's average is nearly clean


def test_same_seed_same_errors_and_bad_settings() -> None:
    a, b = _errors(MTI10, 5.0, 9), _errors(MTI10, 5.0, 9)
    np.testing.assert_array_equal(a.gyro_radps, b.gyro_radps)
    with pytest.raises(ConfigError, match="gyro_noise_density_dps_rthz must be a finite number >= 0"):
        MemsImuModel(gyro_noise_density_dps_rthz=-1.0)
    with pytest.raises(ConfigError, match="speed must have one value per IMU sample"):
        mems_errors(np.arange(3.0), np.zeros(2), MTI10, np.random.default_rng(0))


def test_simulator_mems_imu_and_gnss_outage() -> None:
    from skyfactor.experiments.simulation import load_scene
    from skyfactor.experiments.simulation.simulator import Simulator

    scene = load_scene("open-sky")
    scene = replace(
        scene,
        imu=replace(scene.imu, mems=True),
        gnss=replace(scene.gnss, outage_start_s=3.0, outage_s=2.0),
    )
    sim = Simulator(scene, epochs=8, seed=5)
    rec = sim.run_gnss()
    per_epoch = np.bincount(rec.epoch_index[rec.received], minlength=8)
    assert per_epoch[3] == 0 and per_epoch[4] == 0 and per_epoch[2] > 4 and per_epoch[5] > 4
    imu = sim.imu()
    ideal = Simulator(replace(scene, imu=replace(scene.imu, mems=False, gyro_bias_dps=0.0, gyro_noise_dps=0.0)),
                      epochs=8, seed=5).imu()  # fmt: skip
    err = imu.gyro_radps - ideal.gyro_radps
    assert 0.01 < np.degrees(np.abs(err.mean(axis=0))).max() < 1.0  # a turn-on bias of MTi-10 size
