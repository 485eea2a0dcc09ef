"""RINEX observation files: reader (2.10, 2.11, 3.02-3.05, plain or gzip) and RINEX 3.04 writer.

This module is the entry point: :func:`read_obs` here, and it re-exports the data types, code tables and writer
from the modules that hold them (:mod:`.obsdata`, :mod:`.obs_codes`, :mod:`.rinex_obs_write`); the reader is
split into :mod:`.rinex_obs_header` (header), :mod:`.rinex_obs_epochs2` / :mod:`.rinex_obs_epochs3` (epochs of
each version), :mod:`.obs_values` (value conversion and checks) and :mod:`.rinex_obs_read` (state, assembly).

The reader returns one :class:`ObsData`: epoch arrays of length ``E`` (one entry per observation epoch, epoch
flags 0 and 1) and satellite-record arrays of length ``M`` (one entry per satellite per epoch, contiguous per
epoch, in file order). Observations are keyed by RINEX 3 codes (``C1C``, ``L2W``, ``C2I``...) whatever the
file version, so the rest of skyfactor never sees RINEX 2 codes or the RINEX 3.02 BeiDou labels:

- RINEX 2 two-letter codes are mapped per system with :data:`RINEX2_TO_RINEX3` (written once, as data,
  in :mod:`.obs_codes`);
- in RINEX 3.00-3.02 files, BeiDou band-1 codes ``C1I/L1I/D1I/S1I`` (also ``Q`` and ``X``) mean B1I, which
  RINEX 3.03+ calls band 2: they become ``C2I/L2I/D2I/S2I``.

Epoch times are GPS week + seconds of week in GPST. The seconds are kept exactly as written: the decimal text
``45873.9970000`` becomes the float64 nearest to that decimal, not a sum of rounded parts. When the header's
TIME OF FIRST OBS declares another time system the epochs are converted to GPST: BDT + 14 s; GLO (UTC(SU) +
3 h) - 3 h + leap seconds (LEAP SECONDS header record, else the IERS table); GAL, QZS and IRN are aligned with
GPST and left alone. ``ObsHeader.time_system`` keeps the declared system.

Problems the reader can recover from (a garbled record, an unknown minor version) are collected in
``ObsData.warnings`` as ``file:line: message``; with ``strict=True`` data problems raise
:class:`~skyfactor.errors.InputFileError` instead. Every value is checked where it is read: a value that is
not finite or outside :data:`OBS_VALUE_LIMITS` is blanked with a warning; epoch dates and times must exist.

Every observation epoch is accounted for: one that cannot be used is listed in ``ObsData.unreadable`` (line,
time when readable, reason), in file order, and reported. That covers a garbled or damaged epoch header, a
layout that does not fit the header (RINEX 2 records carry no satellite id, so a blank, missing or extra line
would shift records onto the wrong satellites: the epoch is skipped instead), a wrong satellite count, a
truncated final epoch, an event flag whose lines are satellite records, and an epoch whose time repeats or
goes back (the longest increasing run of times is kept). The reader resynchronises on the next line that is,
or looks like a slightly damaged, epoch header.

Hatanaka (CRINEX) and Unix-compress (``.Z``) files are not read: decompress them first.
"""

from __future__ import annotations

import dataclasses
import gzip
import zlib
from collections.abc import Iterable
from pathlib import Path

from ..errors import InputFileError
from .constellation import Constellation
from .obs_codes import DEFAULT_SIGNAL_PRIORITY, OBS_VALUE_LIMITS, RINEX2_TO_RINEX3
from .obsdata import ObsData, ObsEvent, ObsHeader, SignalSelection, UnreadableEpoch, select_signal
from .rinex_obs_epochs2 import read_data2
from .rinex_obs_epochs3 import read_data3
from .rinex_obs_header import parse_header
from .rinex_obs_read import ObsReader
from .rinex_obs_write import write_obs, write_obs_data

__all__ = [
    "DEFAULT_SIGNAL_PRIORITY",
    "OBS_VALUE_LIMITS",
    "RINEX2_TO_RINEX3",
    "ObsData",
    "ObsEvent",
    "ObsHeader",
    "SignalSelection",
    "UnreadableEpoch",
    "read_obs",
    "select_signal",
    "write_obs",
    "write_obs_data",
]


def _load_lines(path: Path) -> list[bytes]:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputFileError(path, "file not found; check the path to the RINEX observation file") from None
    except IsADirectoryError:
        raise InputFileError(path, "is a directory, not a RINEX observation file") from None
    except OSError as exc:
        raise InputFileError(path, f"cannot read the file: {exc.strerror}") from None
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as exc:
            raise InputFileError(path, f"corrupt gzip file ({exc}); re-download or re-compress it") from None
    elif data[:2] == b"\x1f\x9d":
        raise InputFileError(path, "is Unix-compressed (.Z); decompress it first (gzip -d or uncompress)")
    if not data.strip():
        raise InputFileError(path, "file is empty; expected a RINEX observation file")
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n")
    lines = data.split(b"\n")
    if lines and not lines[-1]:
        lines.pop()
    return lines


def read_obs(path: str | Path, *, systems: Iterable[str] | None = None, strict: bool = False) -> ObsData:
    """Read a RINEX 2.10/2.11/3.02-3.05 observation file (plain or gzip, detected by its magic bytes).

    Args:
        path: the file.
        systems: system letters to keep (e.g. ``"GC"`` or ``["G", "C"]``); records of other systems are not
            stored, but every epoch is. None keeps all. An unknown letter raises ValueError.
        strict: raise :class:`InputFileError` on the first data problem instead of skipping it with a warning.

    Epochs come back in GPST: a file whose TIME OF FIRST OBS declares BDT has 14 s added to every epoch (and
    event) time, GLO is shifted by -3 h + leap seconds; ``header.time_system`` keeps what the file declared.

    Raises:
        InputFileError: file missing, empty, compressed with Hatanaka/Unix compress, not RINEX observation
            data, an unsupported version, a header without END OF HEADER or observation types; in strict mode
            also garbled or truncated data.
    """
    p = Path(path)
    sel = None
    if systems is not None:
        items = systems.split(",") if isinstance(systems, str) else list(systems)
        letters = [ch for item in items for ch in item.strip().upper()]
        for ch in letters:
            Constellation.from_letter(ch)  # ValueError naming the valid letters
        sel = frozenset(letters)
    lines = _load_lines(p)
    reader = ObsReader(str(p), lines, sel, strict)
    parsed = parse_header(str(p), lines, reader.note)
    reader.use_header(parsed)
    header = parsed.header
    if header.version < 3:
        read_data2(reader, parsed.end)
        # systems seen in the data (a mixed RINEX 2 header does not say which), with the header's codes mapped
        seen = list(dict.fromkeys(lay.system for lay in reader.layouts))
        if not seen:
            seen = [header.system if header.system != "M" else "G"]
        codes2 = header.rinex2_obs_types
        obs_types = {s: tuple(RINEX2_TO_RINEX3.get(s, {}).get(c, c) for c in codes2) for s in seen}
        header = dataclasses.replace(header, obs_types=obs_types)
    else:
        read_data3(reader, parsed.end)
    return reader.assemble(header)
