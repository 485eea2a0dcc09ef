"""``experiments/spp.py``: the estimators ``skyfactor spp`` offers, as :class:`Estimator` members."""

from __future__ import annotations

from pathlib import Path

import pytest

from skyfactor.errors import ConfigError
from skyfactor.estimation.solution import Estimator
from skyfactor.experiments.spp import ESTIMATOR_OPTIONS, ESTIMATORS, run_spp


def test_option_names_map_to_estimator_kinds() -> None:
    assert ESTIMATOR_OPTIONS == {
        "wls": Estimator.WLS, "graph": Estimator.FG, "window": Estimator.WINDOW, "ins": Estimator.INS,
    }  # fmt: skip
    assert ESTIMATORS == (Estimator.WLS, Estimator.FG, Estimator.WINDOW, Estimator.INS)


def test_an_estimator_spp_does_not_run_is_refused_before_any_file_is_read(tmp_path: Path) -> None:
    missing = tmp_path / "absent.obs"
    with pytest.raises(
        ConfigError, match=r"run_spp: unknown estimator 'fg-nc'; choose one of wls, fg, window, ins"
    ):
        run_spp(missing, [tmp_path / "absent.nav"], estimator=Estimator.FG_NC)
