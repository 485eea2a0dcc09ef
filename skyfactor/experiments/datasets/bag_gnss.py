"""Raw GNSS measurements in a ROS bag (``ublox_msgs/RxmRAWX``), read into the records the RINEX reader produces.

:func:`read_rawx` reads one topic of a ROS1 (``.bag``) or ROS2 (folder) bag with rosbags and returns an
:class:`~skyfactor.gnss.obsdata.ObsData` like :func:`skyfactor.gnss.rinex_obs.read_obs` does for a RINEX file
(one epoch per message, one record per satellite, observations keyed by RINEX 3 codes), so every estimator runs
unchanged. :func:`write_rawx_bag` is the inverse (the simulator's scene option and the test helpers use it);
``skyfactor bag2rinex`` writes the records as RINEX 3.04.

How a message becomes records, as RTKLIB's u-blox decoder and the RINEX standard do it:

- epoch time = ``rcvTow`` / ``week`` as the receiver stamped them (receiver time, about GPST: a u-blox clock
  steered in whole milliseconds gives epochs such as ``45873.997``; its clock jumps, flagged in ``recStat``,
  are in code and phase alike and counted in the notes), kept to the RINEX resolution of 1e-7 s so that the
  bag and its ``bag2rinex`` file give the same epochs bit for bit;
- ``gnssId`` / ``svId`` -> RINEX satellite id; ``gnssId`` / ``sigId`` -> band and attribute
  (:data:`~.ublox_msgs.SIGNAL_CODES`): ``prMes`` -> ``C..``, ``cpMes`` -> ``L..``, ``doMes`` -> ``D..``,
  ``cno`` -> ``S..``; GLONASS ``freqId`` - 7 -> the header's frequency slots;
- ``trkStat``: a pseudorange without PR_VALID, a phase without CP_VALID (or with ``cpStdev`` 0x0F) is left
  out with its reason (:attr:`RawxRead.dropped`, summarised in the warnings); LLI bit 0 (slip) when the lock
  time is 0, went down, is shorter than the time since the signal was last seen, or the half-cycle-subtracted
  bit flipped; LLI bit 1 when the half-cycle ambiguity is not resolved;
- ``doMes`` is a float32: it becomes the float64 of its shortest decimal (1234.567, not 1234.5670166), the
  value the receiver meant at that precision.

Every message is accounted for: one that cannot be decoded, or whose time repeats or goes back, is an
:class:`~skyfactor.gnss.obsdata.UnreadableEpoch` (``line`` = its 1-based position on the topic); a message
without measurements is an epoch without records; gaps in the time series and a bag that ends early (a
truncated file) are warnings naming the topic and the time. A bag without the topic, a topic of another type or
a bag without any message on it raise :class:`~skyfactor.errors.InputFileError`.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...errors import InputFileError
from ...gnss.constants import SECONDS_PER_WEEK
from ...gnss.obs_values import impossible_values
from ...gnss.obsdata import ObsData, ObsHeader, UnreadableEpoch
from ...gnss.time import gps_leap_seconds, gps_to_datetime, gps_to_unix
from .ublox_msgs import (
    CP_STDEV_INVALID,
    DEFAULT_RAWX_TOPIC,
    GLONASS_FREQ_ID_OFFSET,
    GNSS_ID_SYSTEM,
    LOCKTIME_MAX_MS,
    RAWX_FIELD_NAMES,
    RAWX_MEAS_FIELD_NAMES,
    RAWX_TYPE,
    REC_STAT_CLK_RESET,
    REC_STAT_LEAP_SEC,
    ROS1_MEAS_TYPE,
    ROS2_MEAS_TYPE,
    SIGNAL_CODES,
    SYSTEM_GNSS_ID,
    TRK_STAT_CP_VALID,
    TRK_STAT_HALF_CYC,
    TRK_STAT_PR_VALID,
    TRK_STAT_SUB_HALF_CYC,
    code_signal_ids,
    sat_id,
    ublox_typestore,
)

if TYPE_CHECKING:
    from ...gnss.epoch import MeasurementTable
    from ...gnss.navdata import NavData
    from .config import DatasetConfig

__all__ = [
    "GAP_FACTOR",
    "LOCK_TOLERANCE_MS",
    "DroppedMeasurement",
    "RawxRead",
    "load_bag_gnss",
    "rawx_messages",
    "read_rawx",
    "read_rawx_obs",
    "shortest_float64",
    "write_rawx_bag",
    "write_rawx_messages",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

GAP_FACTOR = 1.5
"""A step between consecutive epochs longer than this times the median step is reported as a gap."""
LOCK_TOLERANCE_MS = 10.0
"""A lock time shorter than the time since the signal was last seen by more than this is a slip [ms] (the
receiver's millisecond clock jumps make the step between epochs 0.996-1.004 s)."""
MAX_LISTED = 5
"""Gaps listed one by one in the warnings (the rest are counted)."""


@dataclass(frozen=True)
class DroppedMeasurement:
    """A measurement (or one of its observables) the reader left out, and why."""

    message: int
    """1-based position of the message on the topic."""
    week: int
    """GPS week of the message."""
    tow_s: float
    """Receiver time of week of the message [s]."""
    sat: str
    """RINEX satellite id, or ``gnssId:svId`` when it has none."""
    signal: str
    """RINEX band + attribute (``1C``), or ``sigId N`` when unknown."""
    what: str
    """``measurement`` (all of it), ``pseudorange`` or ``carrier phase``."""
    reason: str
    """E.g. ``pseudorange not valid (trkStat 0x02)``."""


@dataclass(frozen=True, eq=False)
class RawxRead:
    """What :func:`read_rawx` read from one topic."""

    data: ObsData
    """The records, as :func:`skyfactor.gnss.rinex_obs.read_obs` gives them (warnings included)."""
    bag: Path
    """The bag."""
    topic: str
    """The topic read."""
    msgtype: str
    """Its message type as recorded (``ublox_msgs/msg/RxmRAWX``)."""
    n_messages: int
    """Messages read from the topic (decoded or not)."""
    dropped: tuple[DroppedMeasurement, ...]
    """Measurements and observables left out, in message order."""
    clock_resets: tuple[int, ...]
    """1-based message positions whose ``recStat`` flags a receiver clock reset (a millisecond jump)."""
    decoder: str = "numpy"
    """How the messages were decoded: ``numpy`` (the layout compiled from the definition) or ``rosbags``."""


def _where(bag: Path, topic: str, k: int, week: int | None, tow: float | None) -> str:
    t = "" if week is None or tow is None else f", week {week} tow {tow:.3f}"
    return f"{topic} message {k}{t}"


def _utc_text(t_ns: int) -> str:
    return dt.datetime.fromtimestamp(t_ns * 1e-9, dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")[:-4] + "Z"


def _field(obj: Any, names: Sequence[str], what: str) -> str:
    """The spelling of a field that ``obj`` (a message class or instance) has."""
    have = getattr(obj, "__dataclass_fields__", {})
    for n in names:
        if n in have:
            return n
    raise KeyError(f"{what}: none of the fields {', '.join(names)}")


def _rinex_tow(tow_s: float) -> tuple[int, float]:
    """(week carry, tow) with tow the float nearest its 7-decimal text: what the RINEX writer and reader give."""
    isec = math.floor(tow_s)
    frac = round((tow_s - isec) * 1e7)
    if frac >= 10_000_000:
        isec += 1
        frac -= 10_000_000
    carry, isec = divmod(isec, int(SECONDS_PER_WEEK))
    return carry, float(f"{isec}.{frac:07d}")


def _open(bag: Path) -> Any:
    from rosbags.highlevel import AnyReader

    if not bag.exists():
        raise InputFileError(
            bag, "no such file or folder (the bag with the GNSS measurements); check the path"
        )
    reader = AnyReader([bag], default_typestore=ublox_typestore(ros2=True))
    try:
        reader.open()
    except Exception as exc:  # rosbags raises several unrelated types for broken files
        raise InputFileError(
            bag,
            f"cannot open the bag ({exc}); if the recording was cut short, re-index it "
            "(ROS1: rosbag reindex; ROS2: ros2 bag reindex) and try again",
        ) from None
    return reader


_PRIM = {
    "bool": "?", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "i2", "uint16": "u2",
    "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8", "float32": "f4", "float64": "f8",
}  # fmt: skip
"""ROS primitive type -> numpy type code (little endian)."""

MEAS_DTYPE = np.dtype(
    [
        ("pr_mes", "f8"), ("cp_mes", "f8"), ("do_mes", "f4"), ("gnss_id", "i8"), ("sv_id", "i8"), ("sig_id", "i8"),
        ("freq_id", "i8"), ("locktime", "f8"), ("cno", "f8"), ("pr_stdev", "i8"), ("cp_stdev", "i8"),
        ("do_stdev", "i8"), ("trk_stat", "i8"),
    ]
)  # fmt: skip
"""The measurements of a topic as the reader holds them (canonical names of :data:`RAWX_MEAS_FIELD_NAMES`)."""


class _FastDecoder:
    """Decodes serialised RxmRAWX bytes (ROS1 or little-endian CDR) without building message objects.

    The message layout is compiled once from the typestore's field definitions: fixed-size fields, strings,
    fixed arrays and nested messages before the measurement sequence, whose elements are decoded all at once
    with one numpy structured type. ``ok`` is False for a layout it cannot handle (then the reader falls back
    to rosbags' deserialiser, same results, slower).
    """

    def __init__(self, ts: Any, cdr: bool, head_names: dict[str, str], meas_type: str) -> None:
        self.cdr = cdr
        self.ok = True
        self.steps: list[tuple[str, str, int]] = []  # (kind, numpy code, count): prim | string | array
        self.head_at: dict[str, int] = {}  # canonical name -> index of its step
        self.meas_dtype: np.dtype[Any] | None = None
        self._meas_align = 1
        want = {v: k for k, v in head_names.items()}
        try:
            self._walk(ts, RAWX_TYPE, want, top=True)
            self._compile_meas(ts, meas_type)
        except (KeyError, ValueError, TypeError):
            self.ok = False
        self.ok = self.ok and self.meas_dtype is not None and "meas" in self.head_at

    def _walk(self, ts: Any, name: str, want: dict[str, str], top: bool) -> None:
        from rosbags.interfaces import Nodetype

        for fname, (kind, desc) in ts.fielddefs[name][1]:
            if kind == Nodetype.BASE:
                typ = desc[0]
                if typ == "string":
                    self.steps.append(("string", "", 0))
                else:
                    self.steps.append(("prim", _PRIM[typ], 1))
            elif kind == Nodetype.NAME:
                self._walk(ts, desc, want, top=False)
                continue
            elif kind == Nodetype.ARRAY:
                (sub_kind, sub_desc), n = desc
                if sub_kind != Nodetype.BASE or sub_desc[0] == "string":
                    raise ValueError("array of non-primitives")
                self.steps.append(("array", _PRIM[sub_desc[0]], int(n)))
            elif kind == Nodetype.SEQUENCE and top and want.get(fname) == "meas":
                self.steps.append(("meas", "", 0))
            else:
                raise ValueError(f"unsupported field {fname}")
            if top and fname in want:
                self.head_at[want[fname]] = len(self.steps) - 1

    def _compile_meas(self, ts: Any, meas_type: str) -> None:
        from rosbags.interfaces import Nodetype

        names: list[str] = []
        formats: list[str] = []
        offsets: list[int] = []
        pos = 0
        max_align = 1
        canon: dict[str, str] = {}
        for key, spellings in RAWX_MEAS_FIELD_NAMES.items():
            for sp in spellings:
                canon.setdefault(sp, key)
        for fname, (kind, desc) in ts.fielddefs[meas_type][1]:
            if kind != Nodetype.BASE or desc[0] == "string":
                raise ValueError("measurement with a non-primitive field")
            code = _PRIM[desc[0]]
            size = np.dtype(code).itemsize
            if self.cdr:
                pos = (pos + size - 1) // size * size
                max_align = max(max_align, size)
            canonical = canon.get(fname)
            if canonical is not None and canonical not in names:
                names.append(canonical)
                formats.append("<" + code)
                offsets.append(pos)
            pos += size
        if pos % max_align:
            raise ValueError("measurement size not a multiple of its alignment")
        missing = set(RAWX_MEAS_FIELD_NAMES) - set(names)
        if missing:
            raise KeyError(f"measurement lacks {sorted(missing)}")
        self.meas_dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": pos})
        self._meas_align = max_align

    def decode(self, raw: bytes | memoryview) -> tuple[dict[str, float], bytes]:
        """(head values by canonical name, the bytes of the measurements) of one message."""
        buf = memoryview(raw)
        base = 0
        if self.cdr:
            if bytes(buf[:2]) != b"\x00\x01":
                raise ValueError("not little-endian CDR")
            base = 4
        pos = base
        vals: list[Any] = []
        meas = b""
        assert self.meas_dtype is not None
        for kind, code, n in self.steps:
            if kind == "prim":
                size = np.dtype(code).itemsize
                if self.cdr:
                    pos = base + (pos - base + size - 1) // size * size
                vals.append(struct.unpack_from("<" + _STRUCT[code], buf, pos)[0])
                pos += size
            elif kind == "array":
                size = np.dtype(code).itemsize
                if self.cdr:
                    pos = base + (pos - base + size - 1) // size * size
                vals.append(None)
                pos += size * n
            elif kind == "string":
                if self.cdr:
                    pos = base + (pos - base + 3) // 4 * 4
                (ln,) = struct.unpack_from("<I", buf, pos)
                vals.append(None)
                pos += 4 + ln
            else:
                if self.cdr:
                    pos = base + (pos - base + 3) // 4 * 4
                (count,) = struct.unpack_from("<I", buf, pos)
                pos += 4
                if self.cdr and count:
                    a = self._meas_align
                    pos = base + (pos - base + a - 1) // a * a
                nbytes = count * self.meas_dtype.itemsize
                if pos + nbytes > len(buf):
                    raise ValueError(f"message announces {count} measurements but is {len(buf)} bytes long")
                meas = bytes(buf[pos : pos + nbytes])
                vals.append(count)
                pos += nbytes
        head = {key: vals[i] for key, i in self.head_at.items()}
        return head, meas


_STRUCT = {"?": "?", "u1": "B", "i1": "b", "u2": "H", "i2": "h", "u4": "I", "i4": "i", "u8": "Q", "i8": "q",
           "f4": "f", "f8": "d"}  # fmt: skip


def _ros1_records(data: bytes) -> tuple[list[tuple[dict[str, bytes], bytes]], bool]:
    """(header fields, data) of each ROS1 bag record in ``data``, and whether it ends cleanly.

    A record cut off by the end of ``data`` comes last with the data that is there (so an uncompressed chunk
    of a truncated bag still gives its complete messages).
    """
    out: list[tuple[dict[str, bytes], bytes]] = []
    pos, n = 0, len(data)
    while pos + 4 <= n:
        (hlen,) = struct.unpack_from("<I", data, pos)
        end = pos + 4 + hlen
        if end + 4 > n:
            return out, False
        (dlen,) = struct.unpack_from("<I", data, end)
        out.append((_ros1_fields(data[pos + 4 : end]), data[end + 4 : end + 4 + dlen]))
        if end + 4 + dlen > n:
            return out, False
        pos = end + 4 + dlen
    return out, pos == n


def _ros1_fields(data: bytes) -> dict[str, bytes]:
    """The ``name=value`` fields of a ROS1 record header (or connection header)."""
    fields: dict[str, bytes] = {}
    q = 0
    while q + 4 <= len(data):
        (flen,) = struct.unpack_from("<I", data, q)
        name, _, value = data[q + 4 : q + 4 + flen].partition(b"=")
        fields[name.decode("latin-1")] = value
        q += 4 + flen
    return fields


def _salvage_ros1(path: Path, topic: str) -> tuple[str, str, list[tuple[int, bytes]], bool]:
    """Scan a ROS1 bag whose index is missing or damaged, as ``rosbag reindex`` does.

    Returns (message type, message definition, [(log time ns, raw message)] of ``topic`` in file order, whether
    the file ends inside a record: a truncated recording). Raises ValueError when it is no ROS1 bag.
    """
    import bz2

    raw = path.read_bytes()
    magic = b"#ROSBAG V2.0\n"
    if not raw.startswith(magic):
        raise ValueError("not a ROS1 bag (no '#ROSBAG V2.0' line)")
    records, clean = _ros1_records(raw[len(magic) :])
    conn_ids: set[int] = set()
    msgtype = msgdef = ""
    out: list[tuple[int, bytes]] = []

    def take(fields: dict[str, bytes], data: bytes) -> None:
        nonlocal msgtype, msgdef
        op = fields.get("op", b"")[:1]
        if op == b"\x07" and fields.get("topic", b"").decode("utf-8", "replace") == topic:
            conn_ids.add(struct.unpack("<I", fields["conn"])[0])
            inner = _ros1_fields(data)
            msgtype = inner.get("type", b"").decode("utf-8", "replace")
            msgdef = inner.get("message_definition", b"").decode("utf-8", "replace")
        elif op == b"\x02" and struct.unpack("<I", fields["conn"])[0] in conn_ids:
            sec, nsec = struct.unpack("<II", fields["time"])
            out.append((sec * 1_000_000_000 + nsec, data))

    for i_rec, (fields, data) in enumerate(records):
        if fields.get("op", b"")[:1] != b"\x05":
            take(fields, data)
            continue
        comp = fields.get("compression", b"none").decode("latin-1")
        if comp != "none" and i_rec == len(records) - 1 and not clean:
            break  # a compressed chunk cut short cannot be decompressed
        if comp == "bz2":
            data = bz2.decompress(data)
        elif comp == "lz4":
            from lz4.frame import decompress as lz4_decompress

            data = lz4_decompress(data)
        inner, inner_clean = _ros1_records(data)
        clean &= inner_clean
        for f2, d2 in inner:
            take(f2, d2)
    if msgtype and "/msg/" not in msgtype:
        pkg, _, name = msgtype.partition("/")
        msgtype = f"{pkg}/msg/{name}"
    return msgtype, msgdef, out, not clean


def _topic_error(path: Path, topic: str, topics: dict[str, set[str]]) -> InputFileError:
    rawx = sorted(t for t, types in topics.items() if RAWX_TYPE in types)
    listed = ", ".join(sorted(topics)) or "none"
    hint = (
        f"RxmRAWX topics in the bag: {', '.join(rawx)}; give one as [gnss] topic / --topic"
        if rawx
        else f"the bag has no RxmRAWX topic (topics: {listed})"
    )
    return InputFileError(path, f"no topic {topic}; {hint}")


def _check_type(path: Path, topic: str, types: set[str]) -> None:
    wrong = sorted(t for t in types if t != RAWX_TYPE)
    if wrong:
        raise InputFileError(
            path,
            f"topic {topic} carries {', '.join(wrong)}, not ublox_msgs/RxmRAWX; "
            "give the topic of the u-blox raw measurements",
        )


def read_rawx(
    bag: str | Path,
    topic: str = DEFAULT_RAWX_TOPIC,
    *,
    systems: Iterable[str] | None = None,
    fast: bool = True,
) -> RawxRead:
    """Read the ``ublox_msgs/RxmRAWX`` messages of ``topic`` into observation records (module docstring).

    A ROS1 bag whose index is missing or damaged (a recording cut short) is scanned record by record: every
    complete message is read, and a warning names the topic and the last time read.

    Args:
        bag: a ROS1 ``.bag`` file or a ROS2 bag folder.
        topic: the raw-measurement topic (default the driver's, :data:`~.ublox_msgs.DEFAULT_RAWX_TOPIC`).
        systems: system letters to keep (``"GC"``); None keeps all. Records of other systems are not stored.
        fast: decode the bytes with numpy (layout compiled from the message definition); False uses rosbags'
            deserialiser for every message (same records, about ten times slower).

    Raises:
        InputFileError: the bag is missing or cannot be opened; it has no such topic (the message lists the
            RxmRAWX topics it has); the topic carries another message type; no message on the topic.
    """
    from rosbags.typesys import get_types_from_msg

    path = Path(bag)
    keep_sys = None if systems is None else frozenset(ch for s in systems for ch in s.strip().upper())
    notes: list[str] = []
    source: Iterable[tuple[int, bytes]]
    try:
        reader = _open(path)
    except InputFileError:
        if not path.is_file():
            raise
        try:
            msgtype, msgdef, salvaged, cut = _salvage_ros1(path, topic)
        except (ValueError, OSError, struct.error, KeyError):
            raise _open_error(path) from None
        if not msgtype:
            raise _topic_error(path, topic, {}) from None
        _check_type(path, topic, {msgtype})
        is2 = False
        ts = ublox_typestore(False)
        if msgdef:
            ts.register(get_types_from_msg(msgdef, msgtype))
        last = _utc_text(salvaged[-1][0]) if salvaged else "none"
        notes.append(
            f"{path}: the bag index is {'cut off' if cut else 'missing or damaged'}; {len(salvaged)} message(s) "
            f"of {topic} read by scanning the file (last at bag time {last})"
            + ("; the recording ends there, later messages are lost" if cut else "")
        )
        source = salvaged
        reader = None
    else:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            topics: dict[str, set[str]] = {}
            for c in reader.connections:
                topics.setdefault(c.topic, set()).add(c.msgtype)
            reader.close()
            raise _topic_error(path, topic, topics)
        try:
            _check_type(path, topic, {c.msgtype for c in conns})
        except InputFileError:
            reader.close()
            raise
        is2 = bool(reader.is2)
        ts = reader.typestore if RAWX_TYPE in reader.typestore.fielddefs else ublox_typestore(is2)
        source = ((t_ns, raw) for _c, t_ns, raw in reader.messages(connections=conns))
    try:
        heads, log_ns, meas_arr, counts, undecodable, k, used_fast = _decode_all(
            path, topic, ts, is2, source, fast, notes
        )
    finally:
        if reader is not None:
            reader.close()
    if k == 0:
        raise InputFileError(path, f"no messages on topic {topic}; nothing to read")
    msg_of_row = np.repeat(np.arange(len(heads), dtype=np.int64), counts)
    out = _assemble(path, topic, heads, log_ns, meas_arr, msg_of_row, undecodable, notes, keep_sys)
    return out if used_fast else dataclasses.replace(out, decoder="rosbags")


def _open_error(path: Path) -> InputFileError:
    return InputFileError(
        path,
        "cannot open the bag, and it is no ROS1 bag that could be scanned without its index; "
        "check that it is a ROS1 .bag file or a ROS2 bag folder",
    )


def _decode_all(
    path: Path,
    topic: str,
    ts: Any,
    is2: bool,
    source: Iterable[tuple[int, bytes]],
    fast: bool,
    notes: list[str],
) -> tuple[
    list[tuple[float, int, int, int]],
    list[int],
    npt.NDArray[Any],
    list[int],
    list[tuple[int, int, str]],
    int,
    bool,
]:
    """Decode every message: (heads, log times, measurements, counts per message, undecodable, messages seen,
    whether the numpy decoder was used)."""
    deser = ts.deserialize_cdr if is2 else ts.deserialize_ros1
    msg_cls = ts.types[RAWX_TYPE]
    names = {k: _field(msg_cls, v, RAWX_TYPE) for k, v in RAWX_FIELD_NAMES.items()}
    meas_type = next(
        (t for t in ts.fielddefs if t.startswith("ublox_msgs/msg/RxmRAWX") and t != RAWX_TYPE),
        ROS2_MEAS_TYPE if is2 else ROS1_MEAS_TYPE,
    )
    mnames = {k: _field(ts.types[meas_type], v, meas_type) for k, v in RAWX_MEAS_FIELD_NAMES.items()}
    decoder = _FastDecoder(ts, is2, names, meas_type) if fast else None
    use_fast = decoder is not None and decoder.ok
    heads: list[tuple[float, int, int, int]] = []
    blocks: list[bytes] = []
    rows: list[tuple[Any, ...]] = []
    counts: list[int] = []
    log_ns: list[int] = []
    undecodable: list[tuple[int, int, str]] = []
    k = 0
    get_m = [mnames[f] for f in RAWX_MEAS_FIELD_NAMES]
    try:
        for t_ns, raw in source:
            k += 1
            try:
                if use_fast:
                    assert decoder is not None
                    h, block = decoder.decode(raw)
                    head = (float(h["rcv_tow"]), int(h["week"]), int(h["leap_s"]), int(h["rec_stat"]))
                    n_m = int(h["meas"])
                else:
                    msg: Any = deser(raw, RAWX_TYPE)
                    head = (
                        float(getattr(msg, names["rcv_tow"])),
                        int(getattr(msg, names["week"])),
                        int(getattr(msg, names["leap_s"])),
                        int(getattr(msg, names["rec_stat"])),
                    )
                    meas = getattr(msg, names["meas"])
                    n_m = len(meas)
                    rows.extend(tuple(getattr(m, f) for f in get_m) for m in meas)
            except Exception as exc:  # a damaged message: accounted for, reading goes on
                why = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
                undecodable.append((k, t_ns, why))
                continue
            if use_fast:
                blocks.append(block)
            heads.append(head)
            counts.append(n_m)
            log_ns.append(t_ns)
    except Exception as exc:  # a damaged bag: keep what was read
        last = _utc_text(log_ns[-1]) if log_ns else "the start"
        notes.append(
            f"{path}: {topic}: reading stopped after message {k} (bag time {last}): {exc}; "
            "later messages of the topic are missing"
        )
    if use_fast:
        assert decoder is not None and decoder.meas_dtype is not None
        packed = np.frombuffer(b"".join(blocks), dtype=decoder.meas_dtype)
        meas_arr = np.zeros(packed.shape[0], dtype=MEAS_DTYPE)
        for name in MEAS_DTYPE.names or ():
            meas_arr[name] = packed[name]
    else:
        meas_arr = np.array(rows, dtype=MEAS_DTYPE) if rows else np.zeros(0, dtype=MEAS_DTYPE)
    return heads, log_ns, meas_arr, counts, undecodable, k, use_fast


def _assemble(
    path: Path,
    topic: str,
    heads: list[tuple[float, int, int, int]],
    log_ns: list[int],
    meas: npt.NDArray[Any],
    msg_i: IntArray,
    undecodable: list[tuple[int, int, str]],
    notes: list[str],
    keep_sys: frozenset[str] | None,
) -> RawxRead:
    n_dec = len(heads)
    # message position (1-based) of each decoded message
    bad_pos = sorted(u[0] for u in undecodable)
    pos = np.arange(1, n_dec + len(bad_pos) + 1)
    if bad_pos:
        pos = np.setdiff1d(pos, np.array(bad_pos))
    week_raw = np.array([h[1] for h in heads], dtype=np.int64)
    tow_raw = np.array([h[0] for h in heads], dtype=np.float64)
    leap = np.array([h[2] for h in heads], dtype=np.int64)
    rec_stat = np.array([h[3] for h in heads], dtype=np.int64)
    week = week_raw.copy()
    tow = np.empty(n_dec)
    for i in range(n_dec):
        carry, tow[i] = _rinex_tow(float(tow_raw[i]))
        week[i] += carry
    unreadable: list[UnreadableEpoch] = [
        UnreadableEpoch(
            kk, None, None, f"{topic} message {kk} (bag time {_utc_text(t)}): cannot decode: {why}"
        )
        for kk, t, why in undecodable
    ]
    # times must increase: a repeated or earlier time is not an epoch (the RINEX reader does the same)
    t_abs = week * SECONDS_PER_WEEK + tow
    keep_msg = np.ones(n_dec, dtype=bool)
    bad_time = ~np.isfinite(tow_raw) | (tow_raw < 0.0) | (tow_raw > SECONDS_PER_WEEK + 1.0)
    last = -math.inf
    for i in range(n_dec):
        if bad_time[i]:
            keep_msg[i] = False
            unreadable.append(
                UnreadableEpoch(
                    int(pos[i]), None, None, f"{topic} message {pos[i]}: impossible rcvTow {tow_raw[i]!r}"
                )
            )
        elif t_abs[i] <= last:
            keep_msg[i] = False
            what = "repeats" if t_abs[i] == last else "goes back"
            unreadable.append(
                UnreadableEpoch(
                    int(pos[i]),
                    int(week[i]),
                    float(tow[i]),
                    f"{_where(path, topic, int(pos[i]), int(week[i]), float(tow[i]))}: time {what} "
                    f"(previous epoch {last - week[i] * SECONDS_PER_WEEK:.3f}); message left out",
                )
            )
        else:
            last = float(t_abs[i])
    unreadable.sort(key=lambda u: u.line)
    epoch_of_msg = np.cumsum(keep_msg) - 1  # epoch index of each kept message
    warnings = list(notes)
    m_all = int(meas.shape[0])
    pr = meas["pr_mes"].astype(np.float64)
    cp = meas["cp_mes"].astype(np.float64)
    do = shortest_float64(meas["do_mes"])
    gnss = meas["gnss_id"].astype(np.int64)
    sv = meas["sv_id"].astype(np.int64)
    sig = meas["sig_id"].astype(np.int64)
    freq_id = meas["freq_id"].astype(np.int64)
    lock = meas["locktime"].astype(np.float64)
    cno = meas["cno"].astype(np.float64)
    cp_std = meas["cp_stdev"].astype(np.int64)
    trk = meas["trk_stat"].astype(np.int64)
    dropped: list[DroppedMeasurement] = []

    def drop(rows_: IntArray, what: str, reason: str, sats: Any, sigs: Any) -> None:
        for r in rows_.tolist():
            i = int(msg_i[r])
            dropped.append(
                DroppedMeasurement(int(pos[i]), int(week[i]), float(tow[i]), sats(r), sigs(r), what, reason)
            )

    # satellite ids and signal codes (few distinct pairs: looked up once each)
    sat_key = gnss * 256 + sv
    uk, inv = np.unique(sat_key, return_inverse=True)
    sat_of: list[str | None] = []
    for key in uk.tolist():
        g, s = divmod(key, 256)
        sys_ = GNSS_ID_SYSTEM.get(g)
        sat_of.append(None if sys_ is None else sat_id(sys_, s))
    sig_key = gnss * 256 + sig
    uk2, inv2 = np.unique(sig_key, return_inverse=True)
    inv, inv2 = inv.reshape(-1), inv2.reshape(-1)
    ba_of = [SIGNAL_CODES.get(divmod(key, 256)) for key in uk2.tolist()]

    def sat_txt(r: int) -> str:
        g, sv_r = divmod(int(uk[inv[r]]), 256)
        return sat_of[inv[r]] or f"gnssId {g} svId {sv_r}"

    def sig_txt(r: int) -> str:
        return ba_of[inv2[r]] or f"sigId {divmod(int(uk2[inv2[r]]), 256)[1]}"

    sat_u = np.array([x or "" for x in sat_of], dtype="<U3")
    has_sat = (sat_u != "")[inv]
    has_sig = np.array([x is not None for x in ba_of], dtype=bool)[inv2]
    in_epoch = keep_msg[msg_i] if m_all else np.zeros(0, bool)
    system = sat_u.astype("<U1")[inv]
    selected = np.ones(m_all, dtype=bool) if keep_sys is None else np.isin(system, sorted(keep_sys))
    use = in_epoch & selected
    bad = use & ~has_sat
    unknown_gnss = bad & ~np.isin(gnss, list(GNSS_ID_SYSTEM))
    drop(
        np.flatnonzero(unknown_gnss),
        "measurement",
        "gnssId without RINEX satellites (IMES or unknown)",
        sat_txt,
        sig_txt,
    )
    drop(
        np.flatnonzero(bad & ~unknown_gnss),
        "measurement",
        "svId outside the system's satellite numbers",
        sat_txt,
        sig_txt,
    )
    use &= has_sat
    drop(np.flatnonzero(use & ~has_sig), "measurement", "unknown signal (gnssId, sigId)", sat_txt, sig_txt)
    use &= has_sig
    # duplicates of one signal of one satellite in one message: the first is kept
    sat_idx = inv.astype(np.int64)
    code_idx = inv2.astype(np.int64)
    trip = (msg_i * len(uk) + sat_idx) * len(uk2) + code_idx
    rows_use = np.flatnonzero(use)
    _, first = np.unique(trip[rows_use], return_index=True)
    dup = np.ones(rows_use.size, dtype=bool)
    dup[first] = False
    drop(
        rows_use[dup],
        "measurement",
        "repeats a signal of the satellite in the same message",
        sat_txt,
        sig_txt,
    )
    use[rows_use[dup]] = False
    # validity by trkStat and the values themselves
    pr_ok = use & ((trk & TRK_STAT_PR_VALID) != 0)
    drop(
        np.flatnonzero(use & ~pr_ok), "pseudorange", "not valid (trkStat PR_VALID not set)", sat_txt, sig_txt
    )
    pr_ok &= pr != 0.0
    cp_flag = (trk & TRK_STAT_CP_VALID) != 0
    cp_ok = use & cp_flag & ((cp_std & 0x0F) != CP_STDEV_INVALID)
    # a phase the receiver did not give (0, CP_VALID clear: e.g. before lock) is just missing, not reported
    no_cp = "not valid (trkStat CP_VALID not set)"
    drop(np.flatnonzero(use & ~cp_flag & (cp != 0.0)), "carrier phase", no_cp, sat_txt, sig_txt)
    drop(
        np.flatnonzero(use & cp_flag & ~cp_ok), "carrier phase", "not valid (cpStdev 0x0F)", sat_txt, sig_txt
    )
    cp_ok &= cp != 0.0
    for arr, ok, letter, what in ((pr, pr_ok, "C", "pseudorange"), (cp, cp_ok, "L", "carrier phase")):
        wrong, limits = impossible_values(letter, np.where(ok, arr, np.nan), ~ok)
        drop(np.flatnonzero(wrong), what, f"value outside {limits} or not finite", sat_txt, sig_txt)
        ok &= ~wrong
    do_ok = use & np.isfinite(do)
    wrong_d, _lim = impossible_values("D", np.where(do_ok, do, np.nan), ~do_ok)
    do_ok &= ~wrong_d
    cno_ok = use & (cno > 0.0)
    # loss of lock per (satellite, signal) series over the epochs with a valid phase
    lli = np.zeros(m_all, dtype=np.int8)
    ph = np.flatnonzero(cp_ok)
    if ph.size:
        series = sat_idx[ph] * len(uk2) + code_idx[ph]
        order = np.lexsort((msg_i[ph], series))
        r = ph[order]
        s_sorted = series[order]
        t_r = t_abs[msg_i[r]]
        same = np.zeros(r.size, dtype=bool)
        same[1:] = s_sorted[1:] == s_sorted[:-1]
        prev_lock = np.r_[0.0, lock[r][:-1]]
        gap_ms = np.r_[0.0, np.diff(t_r)] * 1e3
        half_sub = (trk[r] & TRK_STAT_SUB_HALF_CYC) != 0
        prev_half = np.r_[False, half_sub[:-1]]
        slip = lock[r] == 0.0
        slip |= same & (lock[r] < prev_lock)
        slip |= same & (lock[r] + LOCK_TOLERANCE_MS < gap_ms) & (lock[r] < LOCKTIME_MAX_MS)
        slip |= same & (half_sub != prev_half)
        lli[r] = np.where(slip, 1, 0) | np.where((trk[r] & TRK_STAT_HALF_CYC) == 0, 2, 0)
    # one record per (epoch, satellite), in message order of first appearance
    rec_rows = np.flatnonzero(use)
    ep_of_row = epoch_of_msg[msg_i[rec_rows]] if rec_rows.size else np.zeros(0, np.int64)
    rec_key = ep_of_row * len(uk) + sat_idx[rec_rows]
    uniq_rec, first_row, rec_inv = np.unique(rec_key, return_index=True, return_inverse=True)
    order_rec = np.argsort(first_row, kind="stable")  # records in order of appearance
    rank = np.empty_like(order_rec)
    rank[order_rec] = np.arange(order_rec.size)
    rec_of_row = rank[rec_inv]
    n_rec = int(uniq_rec.size)
    rec_sat_idx = (uniq_rec[order_rec] % len(uk)) if n_rec else np.zeros(0, np.int64)
    rec_epoch = (uniq_rec[order_rec] // len(uk)).astype(np.int32) if n_rec else np.zeros(0, np.int32)
    sat_arr = sat_u[rec_sat_idx]
    obs: dict[str, FloatArray] = {}
    lli_d: dict[str, npt.NDArray[np.int8]] = {}
    obs_types: dict[str, list[str]] = {}
    for j, ba in enumerate(ba_of):
        if ba is None:
            continue
        sel = code_idx[rec_rows] == j
        if not np.any(sel):
            continue
        rr = rec_rows[sel]
        tgt = rec_of_row[sel]
        letter = GNSS_ID_SYSTEM[divmod(int(uk2[j]), 256)[0]]
        codes = obs_types.setdefault(letter, [])
        for t_letter, vals, ok in (("C", pr, pr_ok), ("L", cp, cp_ok), ("D", do, do_ok), ("S", cno, cno_ok)):
            code = t_letter + ba
            if code not in codes:
                codes.append(code)
            col = obs.setdefault(code, np.full(n_rec, np.nan))
            okr = ok[rr]
            col[tgt[okr]] = vals[rr][okr]
            if t_letter == "L":
                lc = lli_d.setdefault(code, np.zeros(n_rec, np.int8))
                lc[tgt] = lli[rr]
    for code in obs:
        lli_d.setdefault(code, np.zeros(n_rec, np.int8))
    ssi_d = {code: np.zeros(n_rec, np.int8) for code in obs}
    # obs_types in the order RINEX files list them: per signal C, L, D, S; signals in table order
    band_order = {ba: i for i, ba in enumerate(dict.fromkeys(SIGNAL_CODES.values()))}
    types_sorted = {
        s: tuple(sorted(c, key=lambda code: (band_order[code[1:]], "CLDS".index(code[0]))))
        for s, c in sorted(obs_types.items())
    }
    # GLONASS frequency slots
    slots: dict[str, int] = {}
    slot_warned: set[str] = set()
    glo = np.flatnonzero(use & (gnss == SYSTEM_GNSS_ID["R"]))
    for r_glo in glo.tolist():
        sat = sat_of[int(sat_idx[r_glo])]
        assert sat is not None
        k_slot = int(freq_id[r_glo]) - GLONASS_FREQ_ID_OFFSET
        if sat in slots and slots[sat] != k_slot and sat not in slot_warned:
            slot_warned.add(sat)
            warnings.append(
                f"{path}: {topic}: {sat}: frequency slot changes from {slots[sat]} to {k_slot}; first kept"
            )
        elif -7 <= k_slot <= 6:
            slots.setdefault(sat, k_slot)
    ep_week = week[keep_msg]
    ep_tow = tow[keep_msg]
    ep_pos = pos[keep_msg]
    n_ep = int(ep_week.size)
    # notes: empty messages, gaps, clock resets, left-out measurements
    n_meas = np.bincount(msg_i, minlength=n_dec) if n_dec else np.zeros(0, np.int64)
    empty = np.flatnonzero(keep_msg & (n_meas == 0))
    if empty.size:
        i0 = int(empty[0])
        warnings.append(
            f"{path}: {topic}: {empty.size} message(s) without measurements, their epochs have no satellites "
            f"(first: {_where(path, topic, int(pos[i0]), int(week[i0]), float(tow[i0]))})"
        )
    if n_ep >= 3:
        t_ep = ep_week * SECONDS_PER_WEEK + ep_tow
        step = np.diff(t_ep)
        nominal = float(np.median(step))
        gaps = np.flatnonzero(step > GAP_FACTOR * nominal)
        for g in gaps[:MAX_LISTED].tolist():
            missing = round(step[g] / nominal) - 1
            after = _where(path, topic, int(ep_pos[g]), int(ep_week[g]), float(ep_tow[g]))
            warnings.append(
                f"{path}: {topic}: gap of {step[g]:.3f} s after {after} "
                f"(about {missing} epoch(s) missing at the {nominal:.3g} s interval)"
            )
        if gaps.size > MAX_LISTED:
            warnings.append(f"{path}: {topic}: {gaps.size - MAX_LISTED} more gap(s) in the epochs")
    resets = tuple(int(p) for p in pos[(rec_stat & REC_STAT_CLK_RESET) != 0].tolist())
    if resets:
        warnings.append(
            f"{path}: {topic}: {len(resets)} message(s) flag a receiver clock reset (millisecond jumps in "
            f"code, phase and time tag; the estimated receiver clock takes them), first: message {resets[0]}"
        )
    tally: dict[tuple[str, str], list[DroppedMeasurement]] = {}
    for d in dropped:
        tally.setdefault((d.what, d.reason), []).append(d)
    for (what, reason), items in tally.items():
        d0 = items[0]
        warnings.append(
            f"{path}: {topic}: {len(items)} {what}(s) left out: {reason} (first: "
            f"{_where(path, topic, d0.message, d0.week, d0.tow_s)} {d0.sat} {d0.signal})"
        )
    for u in unreadable:
        warnings.append(f"{path}: {u.reason}")
    leap_known = (rec_stat & REC_STAT_LEAP_SEC) != 0
    header = ObsHeader(
        path=f"{path}#{topic}",
        version=3.04,
        obs_types=types_sorted,
        receiver="u-blox (ROS RxmRAWX)",
        interval_s=round(float(np.median(np.diff(ep_week * SECONDS_PER_WEEK + ep_tow))), 3)
        if n_ep > 1
        else None,
        leap_seconds=int(leap[leap_known][0]) if np.any(leap_known) else None,
        glonass_slots=dict(sorted(slots.items())),
        comments=(f"from ublox_msgs/RxmRAWX on {topic} of {path.name}",),
        time_of_first_obs=(int(ep_week[0]), float(ep_tow[0])) if n_ep else None,
    )
    data = ObsData(
        header=header,
        week=ep_week.astype(np.int64),
        tow_s=ep_tow.astype(np.float64),
        flag=np.zeros(n_ep, dtype=np.int8),
        line=ep_pos.astype(np.int64),
        clock_offset_s=np.full(n_ep, np.nan),
        epoch_index=rec_epoch,
        sat=sat_arr,
        obs=obs,
        lli=lli_d,
        ssi=ssi_d,
        events=(),
        warnings=tuple(warnings),
        unreadable=tuple(unreadable),
    )
    return RawxRead(data, path, topic, RAWX_TYPE, n_dec + len(undecodable), tuple(dropped), resets)


def shortest_float64(x32: npt.ArrayLike) -> FloatArray:
    """float32 values as the float64 of their shortest decimal that reads back as the same float32.

    ``1234.567`` stored as float32 is 1234.5670166015625; this gives float64 ``1234.567`` (as ``repr`` of a
    numpy float32 would), vectorised: per value the fewest decimals d with ``float32(rint(x 10^d) / 10^d) == x``
    (``n / 10^d`` is the float nearest the decimal: both are exact in float64 and IEEE division rounds once;
    d < 0 for large values, whose shortest form ends in zeros).
    """
    a = np.asarray(x32, dtype=np.float32).reshape(-1)
    x = a.astype(np.float64)
    out = np.full(x.shape, np.nan)
    todo = np.isfinite(x)
    out[~todo] = x[~todo]
    big = float(np.max(np.abs(x[todo]))) if todo.any() else 0.0
    d_min = -math.floor(math.log10(big)) if big >= 10.0 else 0
    for d in range(d_min, 13):  # the fewest significant digits first (d < 0: trailing zeros before the point)
        if not todo.any():
            break
        if d < 0:
            n = np.rint(x[todo] / 10.0 ** (-d))
            cand = n * 10.0 ** (-d)
        else:
            n = np.rint(x[todo] * 10.0**d)
            cand = n / 10.0**d
        ok = (cand.astype(np.float32) == a[todo]) & (np.abs(n) < 2.0**53)
        idx = np.flatnonzero(todo)[ok]
        out[idx] = cand[ok]
        todo[idx] = False
    if todo.any():  # tiny magnitudes: the decimal text
        out[todo] = a[todo].astype(str).astype(np.float64)
    return out


def read_rawx_obs(
    bag: str | Path, topic: str = DEFAULT_RAWX_TOPIC, *, systems: Iterable[str] | None = None
) -> ObsData:
    """The records of :func:`read_rawx` only."""
    return read_rawx(bag, topic, systems=systems).data


def load_bag_gnss(config: DatasetConfig, systems: Sequence[str]) -> tuple[ObsData, NavData, MeasurementTable]:
    """``[gnss] source = "bag"``: the bag's records, the RINEX navigation files and the measurement table, as
    :func:`skyfactor.experiments.spp.load_rinex` gives them for a RINEX file."""
    from ...gnss.epoch import build_measurements
    from ...gnss.rinex_nav import read_nav

    gnss = config.gnss
    bag = gnss.bag if gnss.bag is not None else config.obs
    obs = read_rawx_obs(bag, gnss.topic)
    if obs.n_epochs == 0:
        raise InputFileError(
            bag, f"{gnss.topic}: no readable epochs ({len(obs.unreadable)} unreadable messages)"
        )
    nav = read_nav(list(config.nav))
    table = build_measurements(obs, nav, systems=tuple(systems), max_prn=config.max_prn or None)
    return obs, nav, table


def rawx_messages(data: ObsData, *, ros2: bool = False) -> list[tuple[int, Any]]:
    """One ``ublox_msgs/RxmRAWX`` message per epoch of ``data`` with its log time [ns] (the reader's inverse).

    Per record and signal (band + attribute with a C, L or D value) one measurement: ``prMes`` / ``cpMes`` /
    ``doMes`` (0 where missing, with PR_VALID / CP_VALID clear), ``cno`` the S value rounded to whole dB-Hz;
    LLI bit 0 becomes a lock time of 0 (else the lock time grows from 1 s before the signal's first phase),
    LLI bit 1 a clear HALF_CYC bit; GLONASS ``freqId`` from ``header.glonass_slots``; ``leapS`` from the
    header, else the IERS table. The log time is the epoch's UTC time. Message objects are rosbags dataclasses
    of :func:`~.ublox_msgs.ublox_typestore` (ROS1 or ``ros2`` variant), so tests can alter them.

    Raises:
        ValueError: a code no u-blox signal has, or a GLONASS satellite without a frequency slot.
    """
    ts = ublox_typestore(ros2)
    meas_type = ROS2_MEAS_TYPE if ros2 else ROS1_MEAS_TYPE
    msg_t = ts.types[RAWX_TYPE]
    meas_t = ts.types[meas_type]
    mn = {k: _field(meas_t, v, meas_type) for k, v in RAWX_MEAS_FIELD_NAMES.items()}
    hn = {k: _field(msg_t, v, RAWX_TYPE) for k, v in RAWX_FIELD_NAMES.items()}
    sig_ids = code_signal_ids()
    e = data.n_epochs
    signals: dict[str, list[str]] = {}
    for s, codes in data.header.obs_types.items():
        bas = signals.setdefault(s, [])
        for c in codes:
            if c[0] in "CLD" and c[1:] not in bas:
                if (s, c[1:]) not in sig_ids:
                    raise ValueError(f"{s} {c}: no u-blox signal writes this code; drop it before writing")
                bas.append(c[1:])
    nan = np.full(data.sat.shape[0], np.nan)
    zero8 = np.zeros(data.sat.shape[0], np.int8)
    lock_start: dict[tuple[str, str], float] = {}
    t_abs = data.week.astype(np.float64) * SECONDS_PER_WEEK + data.tow_s
    messages: list[tuple[int, Any]] = []
    unix = gps_to_unix(data.week, data.tow_s) if e else np.zeros(0)
    for i in range(e):
        sl = data.epoch_slice(i)
        meas = []
        for r in range(sl.start, sl.stop):
            sat = str(data.sat[r])
            s = sat[0]
            for ba in signals.get(s, ()):
                c_v = float(data.obs.get("C" + ba, nan)[r])
                l_v = float(data.obs.get("L" + ba, nan)[r])
                d_v = float(data.obs.get("D" + ba, nan)[r])
                s_v = float(data.obs.get("S" + ba, nan)[r])
                if not (math.isfinite(c_v) or math.isfinite(l_v) or math.isfinite(d_v)):
                    continue
                li = int(data.lli.get("L" + ba, zero8)[r])
                trk = TRK_STAT_PR_VALID if math.isfinite(c_v) and c_v != 0.0 else 0
                key = (sat, ba)
                if math.isfinite(l_v) and l_v != 0.0:
                    trk |= TRK_STAT_CP_VALID | (0 if li & 2 else TRK_STAT_HALF_CYC)
                    if li & 1 or key not in lock_start:
                        lock_start[key] = float(t_abs[i]) - (0.0 if li & 1 else 1.0)
                start = lock_start.get(key, float(t_abs[i]))
                lock_ms = min(LOCKTIME_MAX_MS, round((float(t_abs[i]) - start) * 1e3))
                freq_id = 0
                if s == "R":
                    if sat not in data.header.glonass_slots:
                        raise ValueError(
                            f"{sat}: no frequency slot in header.glonass_slots (RxmRAWX needs it)"
                        )
                    freq_id = data.header.glonass_slots[sat] + GLONASS_FREQ_ID_OFFSET
                vals = {
                    "pr_mes": c_v if math.isfinite(c_v) else 0.0,
                    "cp_mes": l_v if math.isfinite(l_v) else 0.0,
                    "do_mes": d_v if math.isfinite(d_v) else 0.0,
                    "gnss_id": SYSTEM_GNSS_ID[s],
                    "sv_id": int(sat[1:]) + (100 if s == "S" else 0),
                    "sig_id": sig_ids[(s, ba)],
                    "freq_id": freq_id,
                    "locktime": lock_ms,
                    "cno": max(0, min(127, round(s_v))) if math.isfinite(s_v) else 0,
                    "pr_stdev": 5,
                    "cp_stdev": 2 if trk & TRK_STAT_CP_VALID else CP_STDEV_INVALID,
                    "do_stdev": 5,
                    "trk_stat": trk,
                }
                kw = {mn[k]: v for k, v in vals.items()}
                kw["reserved1"] = 0
                meas.append(meas_t(**kw))
        leap_s = data.header.leap_seconds
        if leap_s is None:
            leap_s = gps_leap_seconds(gps_to_datetime(int(data.week[i]), float(data.tow_s[i])))
        head: dict[str, Any] = {
            hn["rcv_tow"]: float(data.tow_s[i]),
            hn["week"]: int(data.week[i]),
            hn["leap_s"]: int(leap_s),
            hn["rec_stat"]: REC_STAT_LEAP_SEC,
            _field(msg_t, ("numMeas", "num_meas"), RAWX_TYPE): len(meas),
            "version": 1,
            "reserved1": np.zeros(2, np.uint8),
            hn["meas"]: meas,
        }
        messages.append((round(float(unix[i]) * 1e9), msg_t(**head)))
    return messages


def write_rawx_messages(
    path: str | Path,
    messages: Sequence[tuple[int, Any]],
    topic: str = DEFAULT_RAWX_TOPIC,
    *,
    ros2: bool = False,
    mcap: bool = False,
    extra: Sequence[tuple[int, str, str, bytes]] = (),
) -> Path:
    """Write RxmRAWX messages (log time [ns], message) to a ROS1 bag file, or a new ROS2 bag folder (``ros2``;
    SQLite storage, or MCAP with ``mcap``, which stores the message definitions in the bag).

    ``extra``: more (log time [ns], topic, message type, serialised bytes) messages, of types of the standard
    store (tests: a wrong type on the topic, other sensors).
    """
    p = Path(path)
    ts = ublox_typestore(ros2, standard=bool(extra))
    if ros2:
        from rosbags.rosbag2 import Writer as Writer2

        if p.exists():
            raise FileExistsError(f"{p}: exists; a ROS2 bag is written into a new folder")
        from rosbags.rosbag2 import StoragePlugin

        plugin = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
        with Writer2(p, version=8, storage_plugin=plugin) as w2:
            conn = w2.add_connection(topic, RAWX_TYPE, typestore=ts)
            others = {(t, mt): w2.add_connection(t, mt, typestore=ts) for _, t, mt, _ in extra}
            for t_ns, msg in messages:
                w2.write(conn, t_ns, ts.serialize_cdr(msg, RAWX_TYPE))
            for t_ns, t, mt, raw in extra:
                w2.write(others[(t, mt)], t_ns, raw)
        return p
    from rosbags.rosbag1 import Writer

    if p.exists():
        p.unlink()
    with Writer(p) as w:
        conn1 = w.add_connection(topic, RAWX_TYPE, typestore=ts)
        others1 = {(t, mt): w.add_connection(t, mt, typestore=ts) for _, t, mt, _ in extra}
        for t_ns, msg in messages:
            w.write(conn1, t_ns, ts.serialize_ros1(msg, RAWX_TYPE))
        for t_ns, t, mt, raw in extra:
            w.write(others1[(t, mt)], t_ns, raw)
    return p


def write_rawx_bag(
    path: str | Path,
    data: ObsData,
    topic: str = DEFAULT_RAWX_TOPIC,
    *,
    ros2: bool = False,
    mcap: bool = False,
) -> Path:
    """Write the records of ``data`` as RxmRAWX messages, one per epoch (:func:`rawx_messages`), to a bag
    (ROS1 file; ``ros2``: a ROS2 folder, MCAP storage with ``mcap``)."""
    return write_rawx_messages(path, rawx_messages(data, ros2=ros2), topic, ros2=ros2, mcap=mcap)
