"""The ``ublox_msgs/RxmRAWX`` message of the ``ublox`` ROS driver, registered from its ``.msg`` text with rosbags.

No ROS install is needed: the definitions below are the driver's interface (field types, names and constants;
comments shortened), registered into a rosbags typestore by :func:`ublox_typestore`. Two variants exist:

- ROS1 (``ublox`` driver, ROS1 branches): ``RxmRAWX`` with camel-case fields (``rcvTOW``, ``leapS``,
  ``numMeas``...) and a list of ``RxmRAWX_Meas``; its ROS1 MD5 is :data:`ROS1_RAWX_MD5` (what ``rosbag info``
  prints for the driver's bags);
- ROS2 (``ublox`` driver, ROS2 branches): ``RxmRAWX`` with snake-case fields (``rcv_tow``, ``leap_s``...) and a
  list of ``RxmRAWXMeas``.

A ROS1 bag carries the definition its recorder used, so forks (a ``std_msgs/Header`` in front, ``rcvTow``
spelled differently, ``sigId`` instead of a reserved byte) are read from the bag itself; the reader
(:mod:`.bag_gnss`) looks fields up by any of their known spellings (:data:`RAWX_FIELD_NAMES`).

The u-blox numbering of systems and signals (``gnssId``, ``sigId``) and how each maps to RINEX 3 is data here:
:data:`GNSS_ID_SYSTEM`, :data:`SIGNAL_CODES`. Receivers of the M8 generation write 0 in the byte that later
protocol versions call ``sigId`` (the driver's ``reserved0``): 0 is each system's L1 signal (GPS L1 C/A,
BeiDou B1I, ...), so the same table serves both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "CP_STDEV_INVALID",
    "DEFAULT_RAWX_TOPIC",
    "GLONASS_FREQ_ID_OFFSET",
    "GNSS_ID_SYSTEM",
    "LOCKTIME_MAX_MS",
    "RAWX_FIELD_NAMES",
    "RAWX_MEAS_FIELD_NAMES",
    "RAWX_TYPE",
    "REC_STAT_CLK_RESET",
    "REC_STAT_LEAP_SEC",
    "ROS1_MEAS_TYPE",
    "ROS1_RAWX_MD5",
    "ROS1_RAWX_MEAS_MSG",
    "ROS1_RAWX_MSG",
    "ROS2_MEAS_TYPE",
    "ROS2_RAWX_MEAS_MSG",
    "ROS2_RAWX_MSG",
    "SIGNAL_CODES",
    "SYSTEM_GNSS_ID",
    "TRK_STAT_CP_VALID",
    "TRK_STAT_HALF_CYC",
    "TRK_STAT_PR_VALID",
    "TRK_STAT_SUB_HALF_CYC",
    "code_signal_ids",
    "sat_id",
    "ublox_typestore",
]

DEFAULT_RAWX_TOPIC = "/ublox/rxmraw"
"""The driver's raw-measurement topic: the ROS1 node publishes ``rxmraw`` in its private namespace, and its
launch file (``ublox_device.launch``) names the node ``ublox``. (The ROS2 node publishes ``/rxmraw`` unless
namespaced; give ``topic`` then.)"""

RAWX_TYPE = "ublox_msgs/msg/RxmRAWX"
"""The message type name as rosbags spells it (ROS1 ``ublox_msgs/RxmRAWX``)."""
ROS1_MEAS_TYPE = "ublox_msgs/msg/RxmRAWX_Meas"
"""The ROS1 per-measurement type."""
ROS2_MEAS_TYPE = "ublox_msgs/msg/RxmRAWXMeas"
"""The ROS2 per-measurement type."""

ROS1_RAWX_MSG = """\
# RXM-RAWX (0x02 0x15): multi-GNSS raw measurements

uint8 CLASS_ID = 2
uint8 MESSAGE_ID = 21

float64 rcvTOW          # measurement time of week, receiver local time (about GPST) [s]
uint16 week             # GPS week, receiver local time
int8 leapS              # GPS - UTC [s], the receiver's best knowledge
uint8 numMeas           # number of measurements that follow
uint8 recStat           # receiver tracking status bits
uint8 REC_STAT_LEAP_SEC = 1   # leap seconds determined
uint8 REC_STAT_CLK_RESET = 2  # clock reset applied (integer milliseconds)
uint8 version           # message version
uint8[2] reserved1

RxmRAWX_Meas[] meas
"""
"""``ublox_msgs/RxmRAWX`` of the ROS1 driver."""

ROS1_RAWX_MEAS_MSG = """\
# one measurement of RxmRAWX

float64 prMes             # pseudorange [m]
float64 cpMes             # carrier phase [cycles]
float32 doMes             # Doppler [Hz], positive for an approaching satellite
uint8 gnssId              # GNSS identifier
uint8 svId                # satellite number within the GNSS
uint8 reserved0           # sigId in later protocol versions (0 on M8 receivers)
uint8 freqId              # GLONASS only: frequency slot + 7
uint16 locktime           # carrier phase lock time [ms] (at most 64500)
int8 cno                  # carrier-to-noise density [dB-Hz]
uint8 prStdev             # pseudorange sigma, 0.01 * 2^n [m]
uint8 cpStdev             # carrier phase sigma, 0.004 * n [cycles]; 0x0F invalid
uint8 doStdev             # Doppler sigma, 0.002 * 2^n [Hz]

uint8 trkStat             # tracking status bits
uint8 TRK_STAT_PR_VALID = 1
uint8 TRK_STAT_CP_VALID = 2
uint8 TRK_STAT_HALF_CYC = 4
uint8 TRK_STAT_SUB_HALF_CYC = 8

uint8 reserved1
"""
"""``ublox_msgs/RxmRAWX_Meas`` of the ROS1 driver."""

ROS2_RAWX_MSG = """\
# RXM-RAWX (0x02 0x15): multi-GNSS raw measurements

uint8 CLASS_ID = 2
uint8 MESSAGE_ID = 21

float64 rcv_tow          # measurement time of week, receiver local time (about GPST) [s]
uint16 week              # GPS week, receiver local time
int8 leap_s              # GPS - UTC [s]
uint8 num_meas           # number of measurements that follow
uint8 rec_stat           # receiver tracking status bits
uint8 REC_STAT_LEAP_SEC = 1
uint8 REC_STAT_CLK_RESET = 2
uint8 version
uint8[2] reserved1

RxmRAWXMeas[] meas
"""
"""``ublox_msgs/msg/RxmRAWX`` of the ROS2 driver."""

ROS2_RAWX_MEAS_MSG = """\
# one measurement of RxmRAWX

float64 pr_mes
float64 cp_mes
float32 do_mes
uint8 gnss_id
uint8 sv_id
uint8 reserved0
uint8 freq_id
uint16 locktime
int8 cno
uint8 pr_stdev
uint8 cp_stdev
uint8 do_stdev

uint8 trk_stat
uint8 TRK_STAT_PR_VALID = 1
uint8 TRK_STAT_CP_VALID = 2
uint8 TRK_STAT_HALF_CYC = 4
uint8 TRK_STAT_SUB_HALF_CYC = 8

uint8 reserved1
"""
"""``ublox_msgs/msg/RxmRAWXMeas`` of the ROS2 driver."""

ROS1_RAWX_MD5 = "a2df4b27b6a2a1565e42f5669dbb11b5"
"""ROS1 MD5 sum of the driver's ``ublox_msgs/RxmRAWX`` (its generated code carries it): a bag written with
:data:`ROS1_RAWX_MSG` is indistinguishable from one the driver recorded."""

RAWX_FIELD_NAMES: dict[str, tuple[str, ...]] = {
    "rcv_tow": ("rcvTOW", "rcvTow", "rcv_tow"),
    "week": ("week",),
    "leap_s": ("leapS", "leap_s"),
    "rec_stat": ("recStat", "rec_stat"),
    "meas": ("meas", "sv"),
}
"""Per message field, its spellings in the known variants (first found is used)."""
RAWX_MEAS_FIELD_NAMES: dict[str, tuple[str, ...]] = {
    "pr_mes": ("prMes", "pr_mes"),
    "cp_mes": ("cpMes", "cp_mes"),
    "do_mes": ("doMes", "do_mes"),
    "gnss_id": ("gnssId", "gnss_id"),
    "sv_id": ("svId", "sv_id"),
    "sig_id": ("sigId", "sig_id", "reserved0", "reserved2"),
    "freq_id": ("freqId", "freq_id"),
    "locktime": ("locktime", "lockTime", "lock_time"),
    "cno": ("cno", "cNo"),
    "pr_stdev": ("prStdev", "pr_stdev"),
    "cp_stdev": ("cpStdev", "cp_stdev"),
    "do_stdev": ("doStdev", "do_stdev"),
    "trk_stat": ("trkStat", "trk_stat"),
}
"""Per measurement field, its spellings in the known variants."""

REC_STAT_LEAP_SEC = 1
"""``recStat`` bit: leap seconds determined (``leapS`` is valid)."""
REC_STAT_CLK_RESET = 2
"""``recStat`` bit: the receiver clock was reset (a jump of integer milliseconds, applied to code and phase)."""
TRK_STAT_PR_VALID = 1
"""``trkStat`` bit: pseudorange valid."""
TRK_STAT_CP_VALID = 2
"""``trkStat`` bit: carrier phase valid."""
TRK_STAT_HALF_CYC = 4
"""``trkStat`` bit: half-cycle ambiguity resolved (without it: RINEX LLI bit 1)."""
TRK_STAT_SUB_HALF_CYC = 8
"""``trkStat`` bit: half a cycle subtracted from the phase (a change means a half-cycle slip)."""
CP_STDEV_INVALID = 0x0F
"""``cpStdev`` (low 4 bits) that marks the carrier phase invalid."""
LOCKTIME_MAX_MS = 64500
"""Largest carrier lock time the receiver reports [ms]."""
GLONASS_FREQ_ID_OFFSET = 7
"""``freqId`` = GLONASS frequency channel k + 7."""

GNSS_ID_SYSTEM: dict[int, str] = {0: "G", 1: "S", 2: "E", 3: "C", 5: "J", 6: "R", 7: "I"}
"""u-blox ``gnssId`` -> RINEX system letter (4 = IMES has no RINEX satellites)."""
SYSTEM_GNSS_ID: dict[str, int] = {v: k for k, v in GNSS_ID_SYSTEM.items()}
"""RINEX system letter -> u-blox ``gnssId``."""

SIGNAL_CODES: dict[tuple[int, int], str] = {
    (0, 0): "1C", (0, 3): "2L", (0, 4): "2S", (0, 6): "5I", (0, 7): "5Q",  # GPS L1 C/A, L2 CL/CM, L5 I/Q
    (1, 0): "1C",  # SBAS L1 C/A
    (2, 0): "1C", (2, 1): "1B", (2, 3): "5I", (2, 4): "5Q", (2, 5): "7I", (2, 6): "7Q",  # Galileo E1, E5a, E5b
    (2, 8): "6B", (2, 9): "6C", (2, 10): "6A",  # Galileo E6
    (3, 0): "2I", (3, 1): "2I", (3, 2): "7I", (3, 3): "7I", (3, 4): "6I", (3, 10): "6I",  # BeiDou B1I/B2I/B3I
    (3, 5): "1P", (3, 6): "1D", (3, 7): "5P", (3, 8): "5D",  # BeiDou B1C, B2a
    (5, 0): "1C", (5, 1): "1Z", (5, 4): "2S", (5, 5): "2L", (5, 8): "5I", (5, 9): "5Q",  # QZSS
    (6, 0): "1C", (6, 2): "2C",  # GLONASS L1 OF, L2 OF
    (7, 0): "5A",  # NavIC L5 A
}  # fmt: skip
"""(``gnssId``, ``sigId``) -> RINEX 3 band and attribute (``1C``: ``C1C``, ``L1C``, ``D1C``, ``S1C``)."""

_SV_OFFSET = {"S": 100}
"""RINEX PRN = ``svId`` - offset (SBAS: svId 120 is S20)."""
_SV_RANGE = {
    "G": (1, 32),
    "S": (120, 158),
    "E": (1, 36),
    "C": (1, 63),
    "J": (1, 10),
    "R": (1, 32),
    "I": (1, 14),
}
"""Valid ``svId`` per system (GLONASS 255 = slot unknown)."""


def sat_id(system: str, sv_id: int) -> str | None:
    """RINEX 3 satellite id (``G05``) of a u-blox ``svId``, None when the number is outside the system's range."""
    lo, hi = _SV_RANGE[system]
    if not lo <= sv_id <= hi:
        return None
    return f"{system}{sv_id - _SV_OFFSET.get(system, 0):02d}"


def code_signal_ids() -> dict[tuple[str, str], int]:
    """(system letter, RINEX band + attribute) -> the u-blox ``sigId`` writing it (the first in the table)."""
    out: dict[tuple[str, str], int] = {}
    for (gid, sig), ba in SIGNAL_CODES.items():
        out.setdefault((GNSS_ID_SYSTEM[gid], ba), sig)
    return out


def ublox_typestore(ros2: bool = False, *, standard: bool = False) -> Typestore:
    """A rosbags typestore with the driver's RxmRAWX registered (ROS1 or ROS2 variant).

    ``standard`` starts from the standard types (Noetic or Humble: ``sensor_msgs`` ...), else from an empty
    store (cheaper: building the standard store takes a few hundred milliseconds).
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if standard:
        ts = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    else:
        ts = get_typestore(Stores.EMPTY)
    if ros2:
        types = get_types_from_msg(ROS2_RAWX_MSG, RAWX_TYPE)
        types.update(get_types_from_msg(ROS2_RAWX_MEAS_MSG, ROS2_MEAS_TYPE))
    else:
        types = get_types_from_msg(ROS1_RAWX_MSG, RAWX_TYPE)
        types.update(get_types_from_msg(ROS1_RAWX_MEAS_MSG, ROS1_MEAS_TYPE))
    ts.register(types)
    return ts
