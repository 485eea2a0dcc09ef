"""``ins`` in the experiments pipeline: fed by the bag's IMU and the extrinsics; not applicable without an IMU."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from skyfactor.estimation.solution import EpochStatus
from skyfactor.estimation.wls import WlsSettings
from skyfactor.experiments.datasets import load_dataset
from skyfactor.experiments.pipeline import PipelineSettings, parse_methods, run_dataset
from skyfactor.experiments.pipeline.ins import ins_input, ins_settings


def test_ins_runs_on_the_simulated_recording(simulated_dataset: Path) -> None:
    cfg = load_dataset(simulated_dataset)
    inp = ins_input(cfg)
    assert inp.imu.problem == "" and inp.imu.data is not None and inp.imu.data.n >= 300  # 100 Hz, 4 s
    ant, imu_m = cfg.antenna_body_m, cfg.imu_body_m
    assert ant is not None and imu_m is not None
    np.testing.assert_allclose(inp.lever_arm_m, np.subtract(ant, imu_m))
    st = ins_settings(PipelineSettings(), WlsSettings(systems=tuple(cfg.systems)), inp)
    assert st.lever_arm_m == inp.lever_arm_m
    run = run_dataset(cfg, PipelineSettings(methods=parse_methods("wls,ins"), progress=False))
    res = run.results["ins"]
    assert res.applicable, res.reason
    assert "IMU" in res.note and "lever arm" in res.note
    assert res.solution.status.shape == (run.table.n_epochs,)
    # every epoch is accounted for: solved, or not started with the reason
    for s, r in zip(res.solution.status, res.solution.reason, strict=True):
        assert s == EpochStatus.OK.value or r.startswith("ins not started")
    assert np.any(res.solution.ok)


def test_without_imu_topic_ins_is_not_applicable_and_the_rest_runs(
    simulated_dataset: Path, tmp_path: Path
) -> None:
    text = simulated_dataset.read_text()
    text = re.sub(r'imu = "/imu/data"', 'imu = "/no/imu"', text)
    text = re.sub(
        r'= "([^"]+\.(?:rnx|bag|csv))"', lambda m: f'= "{simulated_dataset.parent / m.group(1)}"', text
    )
    text = re.sub(
        r'nav = \["([^"]+)"\]', lambda m: f'nav = ["{simulated_dataset.parent / m.group(1)}"]', text
    )
    p = tmp_path / "dataset.toml"
    p.write_text(text)
    run = run_dataset(load_dataset(p), PipelineSettings(methods=parse_methods("wls,ins"), progress=False))
    ins = run.results["ins"]
    assert not ins.applicable and "needs an IMU" in ins.reason and "no IMU topic /no/imu" in ins.reason
    assert np.all(ins.solution.status == EpochStatus.NOT_APPLICABLE.value)
    assert np.any(run.results["wls"].solution.ok)
    assert any("ins: " in w and "/no/imu" in w for w in run.warnings)
