"""The command line's contract: one exit-code convention, checked options, inputs never overwritten, atomic
outputs (``skyfactor.experiments.cli``, ``outputs``, ``args``)."""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

import pytest

from skyfactor.experiments import cli
from skyfactor.experiments.cli import COMMAND_MODULES, COMMANDS, main
from skyfactor.experiments.results.outputs import (
    OutputPathError,
    atomic_open,
    atomic_write_text,
    check_output_file,
    check_output_folder,
    refuse_clobbering,
    refuse_inputs_in_folder,
    same_file,
    staged_folder,
)
from tests.real_data import real_data

HK = "hk_tst_20190428_ublox_kinematic"
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _err_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The stderr of the last command, which must be exactly one line."""
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _hk_slice(tmp_path: Path, n_epochs: int) -> Path:
    src = real_data(HK, "COM3_190428_124409.obs").read_bytes().split(b"\n")
    out, seen = [], 0
    for line in src:
        if line.startswith(b">"):
            seen += 1
            if seen > n_epochs:
                break
        out.append(line)
    p = tmp_path / "slice.obs"
    p.write_bytes(b"\n".join(out) + b"\n")
    return p


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3-epoch simulated recording written by the ``simulate`` command itself."""
    out = tmp_path_factory.mktemp("cli_rec") / "rec"
    assert main(["simulate", "canyon-regular", "--out", str(out), "--epochs", "3", "--seed", "1"]) == 0
    return out


# ------------------------------------------------------------------------------------------ outputs module
def test_same_file_sees_through_symbolic_and_hard_links(tmp_path: Path) -> None:
    a = tmp_path / "a.obs"
    a.write_text("data")
    (tmp_path / "soft.pos").symlink_to(a)
    os.link(a, tmp_path / "hard.pos")
    assert same_file(a, tmp_path / "soft.pos") and same_file(a, tmp_path / "hard.pos")
    assert same_file(a, tmp_path / "sub" / ".." / "a.obs")
    assert not same_file(a, tmp_path / "other.pos") and not same_file(tmp_path / "x", tmp_path / "y")


def test_refuse_clobbering_names_the_option_and_the_input(tmp_path: Path) -> None:
    obs = tmp_path / "in.obs"
    obs.write_text("x")
    with pytest.raises(OutputPathError, match=r"in\.obs: -o would overwrite the input file .*in\.obs"):
        refuse_clobbering([("-o", obs)], [obs])
    with pytest.raises(OutputPathError, match=r"o\.pos: given as both -o and --csv"):
        refuse_clobbering([("-o", tmp_path / "o.pos"), ("--csv", tmp_path / "o.pos")], [obs])
    refuse_clobbering([("-o", tmp_path / "o.pos"), ("--csv", tmp_path / "o.csv")], [obs])  # fine


def test_refuse_inputs_in_folder_only_for_names_written_there(tmp_path: Path) -> None:
    truth = tmp_path / "epochs.csv"
    truth.write_text("1,2\n")
    with pytest.raises(OutputPathError, match=r"--out: writing epochs\.csv here would overwrite the input"):
        refuse_inputs_in_folder(tmp_path, ("epochs.csv", "*.png"), [truth], "--out")
    refuse_inputs_in_folder(tmp_path, ("metrics.json", "*.png"), [truth], "--out")  # another name: fine
    other = tmp_path / "elsewhere"
    other.mkdir()
    os.link(truth, other / "shot.png")  # a hard link to the input under a name the folder writes
    with pytest.raises(OutputPathError, match=r"writing shot\.png here would overwrite the input"):
        refuse_inputs_in_folder(other, ("*.png",), [truth], "--out")


def test_output_file_checks(tmp_path: Path) -> None:
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(OutputPathError, match=r": -o: is a folder; give the name of a file"):
        check_output_file(tmp_path, "-o")
    with pytest.raises(OutputPathError, match=r"file\.txt/o\.pos: -o: .*file\.txt is a file, not a folder"):
        check_output_file(blocker / "o.pos", "-o")
    with pytest.raises(OutputPathError, match=r"^/proc/o\.pos: -o: cannot create a file in /proc"):
        check_output_file("/proc/o.pos", "-o")
    assert check_output_file(tmp_path / "new" / "deeper" / "o.pos", "-o") == tmp_path / "new/deeper/o.pos"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    assert check_output_file(os.devnull, "-o") == Path(os.devnull)
    assert [p.name for p in tmp_path.iterdir()] == ["file.txt"]  # the write probe left nothing


@pytest.mark.skipif(IS_ROOT, reason="root may write to read-only files and folders")
def test_output_checks_without_permission(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match=r"cannot create a file in .*ro \(Permission denied\)"):
            check_output_file(ro / "o.pos", "-o")
    finally:
        ro.chmod(0o700)


def test_output_folder_checks(tmp_path: Path) -> None:
    f = tmp_path / "taken"
    f.write_text("x")
    with pytest.raises(OutputPathError, match=r"taken: --out: exists and is a file, not a folder"):
        check_output_folder(f, "--out")
    with pytest.raises(OutputPathError, match=r"--out: .*taken is a file, not a folder"):
        check_output_folder(f / "sub", "--out")
    if Path("/sys").is_dir():
        with pytest.raises(OutputPathError, match=r"^/sys/results: --out: cannot create a file in /sys"):
            check_output_folder("/sys/results", "--out")
    assert check_output_folder(tmp_path / "a" / "b", "--out") == tmp_path / "a" / "b"


@pytest.mark.parametrize("interrupt", [RuntimeError("disk on fire"), KeyboardInterrupt()])
def test_interrupted_write_keeps_the_previous_file(tmp_path: Path, interrupt: BaseException) -> None:
    target = tmp_path / "out.csv"
    target.write_text("previous\n")
    target.chmod(0o640)
    with pytest.raises(type(interrupt)), atomic_open(target) as fh:
        fh.write("half a row,")
        raise interrupt
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]  # the temporary file is gone
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # the file's permissions are kept


def test_atomic_write_through_a_symlink_and_into_new_folders(tmp_path: Path) -> None:
    real = tmp_path / "real.txt"
    real.write_text("old")
    (tmp_path / "link.txt").symlink_to(real)
    atomic_write_text(tmp_path / "link.txt", "new")
    assert (tmp_path / "link.txt").is_symlink() and real.read_text() == "new"
    atomic_write_text(tmp_path / "a" / "b" / "c.txt", "deep")
    assert (tmp_path / "a" / "b" / "c.txt").read_text() == "deep"
    with atomic_open(os.devnull) as fh:  # not a regular file: written directly, never replaced
        fh.write("discarded")
    assert Path(os.devnull).is_char_device()


def test_staged_folder_is_all_or_nothing_per_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "res"
    out.mkdir()
    (out / "metrics.json").write_text("old")
    with pytest.raises(RuntimeError), staged_folder(out) as stage:
        (stage / "metrics.json").write_text("new")
        (stage / "epochs.csv").write_text("half")
        raise RuntimeError("interrupted")
    assert [p.name for p in out.iterdir()] == ["metrics.json"]
    assert (out / "metrics.json").read_text() == "old"
    renamed: list[str] = []
    real_replace = os.replace

    def recording_replace(src: str | Path, dst: str | Path) -> None:
        renamed.append(Path(dst).name)
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", recording_replace)
    with staged_folder(out, last=("config.json",)) as stage:
        for name in ("config.json", "metrics.json", "truth/t.csv"):
            (stage / name).parent.mkdir(exist_ok=True)
            (stage / name).write_text(name)
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == [
        "config.json",
        "metrics.json",
        "truth/t.csv",
    ]
    assert (out / "metrics.json").read_text() == "metrics.json"
    assert renamed == ["metrics.json", "t.csv", "config.json"]  # the 'last' file is renamed last
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # the staging folder is gone


# ------------------------------------------------------------------------------------------ exit codes
def _bad_input_argv(name: str, tmp_path: Path) -> list[str]:
    """A command line of command ``name`` whose input file or folder does not exist."""
    gone = tmp_path / "gone"
    return {
        "spp": ["spp", f"{gone}.obs", f"{gone}.nav", "-o", str(tmp_path / "o.pos")],
        "simulate": ["simulate", f"{gone}.toml", "--out", str(tmp_path / "s")],
        "run": ["run", f"{gone}.toml", "--out", str(tmp_path / "r")],
        "demo": ["demo", "--out", str(tmp_path / "taken"), "--epochs", "1"],  # --out is an existing file
        "report": ["report", str(gone)],
        "sky-mask": ["sky-mask", f"{gone}.jpg", "--out", str(tmp_path / "m")],
        "visibility": ["visibility", f"{gone}.toml", "--out", str(tmp_path / "v.csv")],
        "sweep": ["sweep", f"{gone}.toml", "--out", str(tmp_path / "w")],
        "bag2rinex": ["bag2rinex", f"{gone}.bag", "--out", str(tmp_path / "o.rnx")],
    }[name]


@pytest.mark.parametrize("name", list(COMMANDS))
def test_bad_input_exits_1_with_one_line(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "taken").write_text("a file, not a folder")
    rc = main(_bad_input_argv(name, tmp_path))
    line = _err_line(capsys)
    assert rc == cli.EXIT_BAD_INPUT == 1
    if name == "sky-mask":  # per-image failures are reported and the others carried on
        assert re.fullmatch(r".*gone\.jpg: FAILED: .*gone\.jpg: no such file; check the path", line), line
    elif name == "demo":
        assert line.startswith("skyfactor demo: error: ") and "taken: --out: exists and is a file" in line
    else:
        assert line.startswith(f"skyfactor {name}: error: "), line
        assert re.search(r"gone(\.\w+)?: no such (file|folder)", line), line
    assert not any(p.name != "taken" for p in tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("name", list(COMMANDS))
def test_usage_error_exits_2(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([name, "--no-such-option"])
    assert exc.value.code == cli.EXIT_USAGE == 2
    err = capsys.readouterr().err
    assert re.search(
        r"^skyfactor( \S+)?: error: (unrecognized arguments|the following arguments)", err, re.M
    ), err


@pytest.mark.parametrize("name", list(COMMANDS))
@pytest.mark.parametrize("debug", [False, True])
def test_internal_error_exits_3_with_one_line(
    name: str,
    debug: bool,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import importlib

    module = importlib.import_module(COMMAND_MODULES[name])

    def broken(_args: object) -> int:
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(module, "run", broken)
    monkeypatch.delenv("SKYFACTOR_DEBUG", raising=False)
    argv = _bad_input_argv(name, tmp_path) + (["--debug"] if debug else [])
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == cli.EXIT_INTERNAL == 3
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"skyfactor {name}: internal error: ZeroDivisionError: float division by zero")
    assert "a bug in skyfactor" in last
    assert ("Traceback" in err) is debug
    if not debug:
        assert len(err.strip().splitlines()) == 1 and "--debug" in last


def test_debug_from_the_environment_and_interrupt(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from skyfactor.experiments.cli import report as cmd_report

    def broken(_args: object) -> int:
        raise IndexError("boolean index did not match")

    monkeypatch.setattr(cmd_report, "run", broken)
    monkeypatch.setenv("SKYFACTOR_DEBUG", "1")
    assert main(["report", str(tmp_path)]) == 3
    assert "Traceback" in capsys.readouterr().err

    def interrupted(_args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_report, "run", interrupted)
    assert main(["report", str(tmp_path)]) == cli.EXIT_INTERRUPTED == 130
    assert _err_line(capsys) == "skyfactor report: interrupted"


def test_oserror_on_a_named_file_is_bad_input(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from skyfactor.experiments.cli import report as cmd_report

    def denied(_args: object) -> int:
        raise PermissionError(13, "Permission denied", "/data/metrics.json")

    monkeypatch.setattr(cmd_report, "run", denied)
    assert main(["report", str(tmp_path)]) == 1
    assert _err_line(capsys) == "skyfactor report: error: /data/metrics.json: Permission denied"


# ------------------------------------------------------------------------------------------ option values
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["spp", "a.obs", "b.nav", "-o", "o.pos", "--max-prn", "G=" + "9" * 30],
            r"--max-prn: .*within \[1, 99\]",
        ),
        (["spp", "a.obs", "b.nav", "-o", "o.pos", "--max-prn", "C63"], r"--max-prn: expected SYS=N"),
        (["spp", "a.obs", "b.nav", "-o", "o.pos", "--max-prn", "X=3"], r"--max-prn: .*unknown GNSS system"),
        (
            ["spp", "a.obs", "b.nav", "-o", "o.pos", "--elev-mask-deg", "nan"],
            r"--elev-mask-deg: must be a finite",
        ),
        (
            ["spp", "a.obs", "b.nav", "-o", "o.pos", "--elev-mask-deg", "91"],
            r"within \[-90, 90\] deg, got 91",
        ),
        (
            ["spp", "a.obs", "b.nav", "-o", "o.pos", "--cn0-mask-dbhz", "inf"],
            r"--cn0-mask-dbhz: must be a finite",
        ),
        (["spp", "a.obs", "b.nav", "-o", "o.pos", "--systems", "G,X"], r"--systems: unknown GNSS system"),
        (["simulate", "open-sky", "--out", "d", "--epochs", "0"], r"--epochs: must be within \[1, 86400\]"),
        (["simulate", "open-sky", "--out", "d", "--epochs", "1e9"], r"--epochs: expected an integer"),
        (["simulate", "open-sky", "--out", "d", "--seed", "-1"], r"--seed: must be within \[0, 4294967295\]"),
        (["run", "d.toml", "--out", "d", "--elev-mask-deg=-inf"], r"--elev-mask-deg: must be a finite"),
        (["run", "d.toml", "--out", "d", "--methods", "wls,nope"], r"--methods: unknown method 'nope'"),
        (["run", "d.toml", "--out", "d", "--systems", ""], r"--systems: no GNSS systems given"),
        (["demo", "--epochs", "-3"], r"--epochs: must be within \[1, 86400\]"),
        (
            ["sky-mask", "a.jpg", "--out", "m", "--work-size", "0"],
            r"--work-size: must be within \[16, 4096\] px",
        ),
        (["sky-mask", "a.jpg", "--out", "m", "--work-size", "100000"], r"--work-size: must be within"),
        (
            ["sky-mask", "a.jpg", "--out", "m", "--circle-radius", "0"],
            r"--circle-radius: must be within \(0, ",
        ),
        (["sky-mask", "a.jpg", "--out", "m", "--circle-radius", "inf"], r"--circle-radius: must be a finite"),
        (["visibility", "d.toml", "--out", "v.csv", "--elev-mask-deg", "1e400"], r"must be a finite"),
    ],
)
def test_option_values_are_checked_when_parsed(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"skyfactor {argv[0]}: error: argument " in err and re.search(message, err), err


# ------------------------------------------------------------------------------------------ end to end
def test_spp_never_overwrites_its_inputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    obs = _hk_slice(tmp_path, 3)
    nav = tmp_path / "hksc1180.19n"
    nav.write_bytes(real_data(HK, "hksc1180.19n").read_bytes())
    before = {p: p.read_bytes() for p in (obs, nav)}
    (tmp_path / "soft.pos").symlink_to(obs)
    os.link(nav, tmp_path / "hard.pos")
    cases = [
        (["-o", str(obs)], r"slice\.obs: -o would overwrite the input file .*slice\.obs"),
        (["-o", str(nav)], r"hksc1180\.19n: -o would overwrite the input file"),
        (["-o", str(tmp_path / "soft.pos")], r"soft\.pos: -o would overwrite the input file .*slice\.obs"),
        (["-o", str(tmp_path / "hard.pos")], r"hard\.pos: -o would overwrite the input file .*hksc1180\.19n"),
        (["-o", str(tmp_path / "a.pos"), "--csv", str(obs)], r"--csv would overwrite the input file"),
        (["-o", str(tmp_path / "a.pos"), "--csv", str(tmp_path / "a.pos")], r"given as both -o and --csv"),
        (["-o", str(tmp_path)], r"-o: is a folder"),
        (["-o", str(tmp_path / "a.pos"), "--csv", ""], r"'': --csv: not a file name"),
        (["-o", str(obs / "o.pos")], r"slice\.obs is a file, not a folder"),
        (["-o", "/proc/skyfactor.pos"], r"/proc/skyfactor\.pos: -o: cannot create a file in /proc"),
    ]
    for extra, message in cases:
        rc = main(["spp", str(obs), str(nav), "-q", *extra])
        line = _err_line(capsys)
        assert rc == 1 and line.startswith("skyfactor spp: error: ") and re.search(message, line), line
    assert {p: p.read_bytes() for p in (obs, nav)} == before
    assert not (tmp_path / "a.pos").exists()
    # a missing folder on the way to an output is created, as for every command
    assert main(["spp", str(obs), str(nav), "-q", "-o", str(tmp_path / "new" / "o.pos")]) == 0
    assert (tmp_path / "new" / "o.pos").read_text().count("\n") > 3


def test_interrupted_spp_csv_keeps_the_previous_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from skyfactor.experiments.results import solution_io

    obs = _hk_slice(tmp_path, 3)
    nav = str(real_data(HK, "hksc1180.19n"))
    out, csv_path = tmp_path / "o.pos", tmp_path / "o.csv"
    assert main(["spp", str(obs), nav, "-q", "-o", str(out), "--csv", str(csv_path)]) == 0
    previous = csv_path.read_bytes()
    calls = {"n": 0}
    real_fmt = solution_io._fmt

    def failing_fmt(v: float) -> str:  # dies after a few fields, with part of the file written
        calls["n"] += 1
        if calls["n"] > 20:
            raise KeyboardInterrupt
        return real_fmt(v)

    monkeypatch.setattr(solution_io, "_fmt", failing_fmt)
    assert main(["spp", str(obs), nav, "-q", "-o", str(out), "--csv", str(csv_path)]) == 130
    assert csv_path.read_bytes() == previous
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.csv", "o.pos", "slice.obs"]


def test_run_refuses_a_folder_that_would_overwrite_its_truth(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the truth trajectory saved as epochs.csv beside the dataset file: --out . would overwrite it
    truth = tmp_path / "epochs.csv"
    truth.write_bytes((recording / "truth" / "trajectory.csv").read_bytes())
    text = (recording / "dataset.toml").read_text()
    text = text.replace('path = "truth/trajectory.csv"', f'path = "{truth}"')
    for rel in ("obs.rnx", "nav.rnx", "truth/signals.csv", "sensors.bag"):
        text = text.replace(f'"{rel}"', f'"{recording / rel}"')
    toml = tmp_path / "dataset.toml"
    toml.write_text(text)
    before = truth.read_bytes()
    rc = main(["run", str(toml), "--out", str(tmp_path), "--methods", "wls", "--no-plots", "-q"])
    line = _err_line(capsys)
    assert rc == 1 and re.search(
        r"--out: writing epochs\.csv here would overwrite the input .*epochs\.csv", line
    )
    assert truth.read_bytes() == before and not (tmp_path / "metrics.json").exists()
    (tmp_path / "file").write_text("x")
    assert main(["run", str(toml), "--out", str(tmp_path / "file"), "--methods", "wls", "-q"]) == 1
    assert "file: --out: exists and is a file, not a folder" in _err_line(capsys)


def test_interrupted_run_leaves_the_previous_result_folder(
    recording: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from skyfactor.experiments.results import folder as results

    out = tmp_path / "res"
    argv = ["run", str(recording / "dataset.toml"), "--out", str(out), "--methods", "wls", "--no-plots", "-q"]
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"metrics.json", "config.json", "epochs.csv", "table.md"}
    real = results._write_epochs_csv

    def dies_midway(path: Path, run: object) -> None:
        real(path, run)  # type: ignore[arg-type]
        with path.open("a") as fh:
            fh.write("half a row")
        raise KeyboardInterrupt

    monkeypatch.setattr(results, "_write_epochs_csv", dies_midway)
    assert main(argv) == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no staging folder left either
    assert json.loads(before["metrics.json"])["epochs"] == 3


def test_visibility_and_report_refuse_their_inputs(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    toml = recording / "dataset.toml"
    before = toml.read_bytes()
    assert main(["visibility", str(toml), "--out", str(toml), "-q"]) == 1
    assert re.search(r"dataset\.toml: --out would overwrite the input file", _err_line(capsys))
    assert main(["visibility", str(toml), "--out", str(recording / "truth" / "signals.csv"), "-q"]) == 1
    assert "signals.csv: --out would overwrite the input file" in _err_line(capsys)
    assert toml.read_bytes() == before
    res = tmp_path / "res"
    res.mkdir()
    (res / "metrics.json").write_text(json.dumps({"dataset": "x", "epochs": 1, "methods": {}}))
    assert main(["report", str(res), "-o", str(res / "metrics.json")]) == 1
    assert "metrics.json: -o would overwrite the input file" in _err_line(capsys)
    assert json.loads((res / "metrics.json").read_text())["dataset"] == "x"
    assert main(["report", str(res / "metrics.json")]) == 1
    assert "metrics.json: not a folder" in _err_line(capsys)


def test_sky_mask_refuses_to_overwrite_an_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2
    import numpy as np

    img = np.full((64, 64, 3), 200, np.uint8)
    for name in ("a.png", "a.jpg"):
        cv2.imwrite(str(tmp_path / name), img)
    before = (tmp_path / "a.png").read_bytes()
    assert main(["sky-mask", str(tmp_path / "a.png"), "--out", str(tmp_path)]) == 1
    assert re.search(r"a\.png: --out would overwrite the input file", _err_line(capsys))
    assert (
        main(["sky-mask", str(tmp_path / "a.jpg"), str(tmp_path / "a.png"), "--out", str(tmp_path / "m")])
        == 1
    )
    assert "the masks of" in _err_line(capsys) and not (tmp_path / "m").exists()
    assert (tmp_path / "a.png").read_bytes() == before
    assert main(["sky-mask", str(tmp_path / "a.jpg"), "--out", ""]) == 1  # not the current folder
    assert "'': --out: empty folder name" in _err_line(capsys)


def test_simulate_refuses_a_scene_file_it_would_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import skyfactor.experiments.simulation as simulation

    scene = tmp_path / "dataset.toml"
    scene.write_bytes((Path(simulation.__file__).parent / "scenes" / "open-sky.toml").read_bytes())
    assert main(["simulate", str(scene), "--out", str(tmp_path), "--epochs", "1"]) == 1
    assert re.search(r"--out: writing dataset\.toml here would overwrite the input", _err_line(capsys))
    assert [p.name for p in tmp_path.iterdir()] == ["dataset.toml"]


def test_a_broken_command_module_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib

    real_import = importlib.import_module

    def broken_import(name: str) -> object:
        if name == COMMAND_MODULES["report"]:
            raise ImportError("numpy.core.multiarray failed to import")
        return real_import(name)

    monkeypatch.setattr(importlib, "import_module", broken_import)
    monkeypatch.delenv("SKYFACTOR_DEBUG", raising=False)
    assert main(["report", "x"]) == 3
    line = _err_line(capsys)
    assert line.startswith("skyfactor: internal error: ImportError: numpy.core.multiarray failed to import")


def test_console_script_exit_codes(tmp_path: Path) -> None:
    """The real process: usage error 2, bad input 1, each with its one-line message."""
    import subprocess
    import sys

    def run(*argv: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "skyfactor", *argv], capture_output=True, text=True, timeout=120
        )

    usage = run("spp", "a.obs", "b.nav", "-o", str(tmp_path / "o.pos"), "--elev-mask-deg", "nan")
    assert usage.returncode == 2 and "argument --elev-mask-deg: must be a finite number" in usage.stderr
    bad = run("report", str(tmp_path / "gone"))
    assert bad.returncode == 1 and "Traceback" not in bad.stderr
    assert (
        bad.stderr.strip()
        == f"skyfactor report: error: {tmp_path / 'gone'}: no such folder (a result folder of "
        "'skyfactor run'); check the path"
    )


def test_staged_simulate_writes_the_same_files_as_the_library(tmp_path: Path) -> None:
    """Staging the recording changes where it is written first, not a byte of it."""
    from skyfactor.experiments.simulation import load_scene, simulate

    simulate(load_scene("open-sky"), tmp_path / "api", epochs=2, seed=7, sensors=False)
    argv = [
        "simulate",
        "open-sky",
        "--out",
        str(tmp_path / "cli"),
        "--epochs",
        "2",
        "--seed",
        "7",
        "--no-sensors",
    ]
    assert main(argv) == 0

    def tree(root: Path) -> dict[str, bytes]:
        return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}

    api, cli_files = tree(tmp_path / "api"), tree(tmp_path / "cli")
    assert {"obs.rnx", "nav.rnx", "dataset.toml", "truth/trajectory.csv"} <= set(api)
    assert cli_files == api


def test_sigterm_mid_simulation_leaves_no_partial_files(tmp_path: Path) -> None:
    """A terminated console-script run exits 143 and removes its staging folder (nothing half-written)."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "rec"
    out.mkdir()
    (out / "obs.rnx").write_text("previous recording\n")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "skyfactor",
            "simulate",
            "canyon-regular",
            "--out",
            str(out),
            "--epochs",
            "600",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60.0
    while not any(p.name.startswith(".skyfactor-partial-") for p in out.iterdir()):  # writing has started
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == cli.EXIT_TERMINATED == 143, err
    assert err.strip().splitlines()[-1] == "skyfactor simulate: terminated"
    assert [p.name for p in out.iterdir()] == ["obs.rnx"]  # no staging folder, the old file untouched
    assert (out / "obs.rnx").read_text() == "previous recording\n"
