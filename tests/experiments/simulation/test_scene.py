"""Scene files: built-ins load, mistakes are reported with where and what to do."""

from __future__ import annotations

from pathlib import Path

import pytest

from skyfactor.errors import ConfigError
from skyfactor.experiments.simulation import builtin_scene_names, load_scene, parse_scene


def test_builtins_load_with_the_paper_place_and_day() -> None:
    names = builtin_scene_names()
    assert {"canyon-regular", "canyon-irregular", "open-sky"} <= set(names)
    for name in names:
        scene = load_scene(name)
        assert scene.name == name
        assert abs(scene.lat_deg - 22.30) < 0.01 and abs(scene.lon_deg - 114.18) < 0.02
        assert scene.start_utc.date().isoformat() == "2019-07-12"
    assert load_scene("canyon-regular").layout is not None
    assert load_scene("open-sky").layout is None


def test_unknown_key_is_an_error_naming_the_table() -> None:
    with pytest.raises(ConfigError, match=r"\[layout\] has unknown key 'street_widht_m'"):
        parse_scene({"scene": {"name": "x"}, "layout": {"street_widht_m": 20.0}}, "t.toml")


def test_unknown_scene_lists_the_builtins() -> None:
    with pytest.raises(ConfigError, match=r"built-ins: .*canyon-regular"):
        load_scene("canyon-nowhere")


def test_bad_values_are_reported(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"\[camera\] model must be paper"):
        parse_scene({"scene": {"name": "x"}, "camera": {"model": "pinhole"}})
    with pytest.raises(ConfigError, match="needs a non-empty name"):
        parse_scene({"scene": {}})
    with pytest.raises(ConfigError, match=r"min > max"):
        parse_scene({"scene": {"name": "x"}, "layout": {"left_height_m": [80.0, 20.0]}})
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene\nname = 1")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_scene(bad)


def test_example_scene_file_loads() -> None:
    from pathlib import Path

    from skyfactor.experiments.simulation import load_scene

    scene = load_scene(Path(__file__).parents[3] / "examples" / "scene_ne_street.toml")
    assert scene.name == "ne-street" and scene.layout.street_width_m == 28.0
