"""Raw u-blox measurements (``ublox_msgs/RxmRAWX``) in ROS bags: the message definition, the reader's records
(round trips through ROS1 and ROS2 bags, both decoders), trkStat / lock-time handling and every kind of bad
input (no topic, wrong type, no messages, empty messages, gaps, repeated times, damaged and truncated bags)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skyfactor.errors import InputFileError
from skyfactor.experiments.datasets.bag_gnss import (
    RawxRead,
    rawx_messages,
    read_rawx,
    shortest_float64,
    write_rawx_bag,
    write_rawx_messages,
)
from skyfactor.experiments.datasets.ublox_msgs import (
    DEFAULT_RAWX_TOPIC,
    RAWX_TYPE,
    ROS1_RAWX_MD5,
    SIGNAL_CODES,
    TRK_STAT_CP_VALID,
    TRK_STAT_HALF_CYC,
    TRK_STAT_PR_VALID,
    TRK_STAT_SUB_HALF_CYC,
    code_signal_ids,
    sat_id,
    ublox_typestore,
)

from ..rawx_tools import SLOTS, TOWS, assert_same_records, small_obs


def test_the_ros1_definition_has_the_drivers_md5() -> None:
    ts = ublox_typestore()
    assert ts.generate_msgdef(RAWX_TYPE)[1] == ROS1_RAWX_MD5


def test_every_signal_code_maps_back_to_a_signal_id() -> None:
    ids = code_signal_ids()
    for (gid, sig), ba in SIGNAL_CODES.items():
        system = {0: "G", 1: "S", 2: "E", 3: "C", 5: "J", 6: "R", 7: "I"}[gid]
        assert SIGNAL_CODES[(gid, ids[(system, ba)])] == ba, (gid, sig)
    assert sat_id("S", 120) == "S20"
    assert sat_id("J", 1) == "J01"
    assert sat_id("R", 255) is None


@pytest.mark.parametrize(
    ("ros2", "mcap"), [(False, False), (True, False), (True, True)], ids=["ros1", "ros2", "mcap"]
)
@pytest.mark.parametrize("fast", [True, False], ids=["numpy", "rosbags"])
def test_records_round_trip_through_a_bag(tmp_path: Path, ros2: bool, mcap: bool, fast: bool) -> None:
    src = small_obs()
    bag = write_rawx_bag(tmp_path / ("b" if ros2 else "b.bag"), src, ros2=ros2, mcap=mcap)
    got = read_rawx(bag, fast=fast)
    assert_same_records(got.data, src)
    assert got.data.header.glonass_slots == SLOTS
    assert got.data.header.leap_seconds == 18
    assert got.dropped == ()
    assert got.data.warnings == ()
    assert got.n_messages == len(TOWS)
    assert got.decoder == ("numpy" if fast else "rosbags")


def test_both_decoders_agree_on_a_forks_definition_with_a_header(tmp_path: Path) -> None:
    """A fork's RxmRAWX (a std_msgs/Header in front, rcvTow spelled differently) is read from the bag's own
    definition, by the numpy decoder and by rosbags alike."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    fork = "std_msgs/Header header\nfloat64 rcvTow\nuint16 week\nint8 leapS\nuint8 numMeas\nuint8 recStat\n"
    fork += "uint8[3] reserved1\nRxmRAWX_Meas[] meas\n"
    meas_def = "float64 prMes\nfloat64 cpMes\nfloat32 doMes\nuint8 gnssId\nuint8 svId\nuint8 sigId\n"
    meas_def += "uint8 freqId\nuint16 locktime\nint8 cno\nuint8 prStdev\nuint8 cpStdev\nuint8 doStdev\n"
    meas_def += "uint8 trkStat\nuint8 reserved3\n"
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg(fork, RAWX_TYPE))
    ts.register(get_types_from_msg(meas_def, "ublox_msgs/msg/RxmRAWX_Meas"))
    T = ts.types
    src = small_obs()
    bag = tmp_path / "fork.bag"
    with Writer(bag) as w:
        conn = w.add_connection("/gnss/rawx", RAWX_TYPE, typestore=ts)
        for t_ns, msg in rawx_messages(src):
            meas = [
                T["ublox_msgs/msg/RxmRAWX_Meas"](
                    prMes=m.prMes, cpMes=m.cpMes, doMes=m.doMes, gnssId=m.gnssId, svId=m.svId, sigId=m.reserved0,
                    freqId=m.freqId, locktime=m.locktime, cno=m.cno, prStdev=m.prStdev, cpStdev=m.cpStdev,
                    doStdev=m.doStdev, trkStat=m.trkStat, reserved3=0,
                )
                for m in msg.meas
            ]  # fmt: skip
            stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
            out = T[RAWX_TYPE](
                header=T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="gps"),
                rcvTow=msg.rcvTOW, week=msg.week, leapS=msg.leapS, numMeas=len(meas), recStat=msg.recStat,
                reserved1=np.zeros(3, np.uint8), meas=meas,
            )  # fmt: skip
            w.write(conn, t_ns, ts.serialize_ros1(out, RAWX_TYPE))
    fast, slow = read_rawx(bag, "/gnss/rawx"), read_rawx(bag, "/gnss/rawx", fast=False)
    assert (fast.decoder, slow.decoder) == ("numpy", "rosbags")
    assert_same_records(fast.data, src)
    assert_same_records(slow.data, src)


def _messages_with(change: Any) -> list[tuple[int, Any]]:
    msgs = rawx_messages(small_obs())
    for k, (_t, msg) in enumerate(msgs):
        change(k, msg)
    return msgs


def _read(tmp_path: Path, msgs: list[tuple[int, Any]], **kw: Any) -> RawxRead:
    return read_rawx(write_rawx_messages(tmp_path / "t.bag", msgs, **kw))


def test_trkstat_invalid_pseudorange_and_phase_are_left_out_with_a_reason(tmp_path: Path) -> None:
    def change(k: int, msg: Any) -> None:
        if k == 1:
            msg.meas[0].trkStat &= ~TRK_STAT_PR_VALID  # G05 L1 C/A pseudorange
            msg.meas[2].trkStat &= ~TRK_STAT_CP_VALID  # G12 L1 C/A phase
            msg.meas[3].cpStdev = 0x0F  # G12 L2 CL phase marked invalid by its sigma

    got = _read(tmp_path, _messages_with(change))
    d = got.data
    rows = d.epoch_slice(1)
    g05, g12 = rows.start, rows.start + 1
    assert d.sat[g05] == "G05" and d.sat[g12] == "G12"
    assert np.isnan(d.obs["C1C"][g05]) and np.isfinite(d.obs["L1C"][g05]) and np.isfinite(d.obs["D1C"][g05])
    assert np.isnan(d.obs["L1C"][g12]) and np.isfinite(d.obs["C1C"][g12])
    assert np.isnan(d.obs["L2L"][g12]) and np.isfinite(d.obs["C2L"][g12])
    reasons = {(x.sat, x.signal, x.what, x.reason) for x in got.dropped}
    assert reasons == {
        ("G05", "1C", "pseudorange", "not valid (trkStat PR_VALID not set)"),
        ("G12", "1C", "carrier phase", "not valid (trkStat CP_VALID not set)"),
        ("G12", "2L", "carrier phase", "not valid (cpStdev 0x0F)"),
    }
    assert all(x.message == 2 and x.tow_s == TOWS[1] for x in got.dropped)
    assert any(
        "/ublox/rxmraw: 1 pseudorange(s) left out: not valid (trkStat PR_VALID not set) "
        "(first: /ublox/rxmraw message 2, week 2051 tow 45874.997 G05 1C)" in w
        for w in d.warnings
    )


def test_lock_time_and_half_cycle_bits_become_rinex_lli(tmp_path: Path) -> None:
    """LLI bit 0 when the lock time is 0, went down, is shorter than the time since the last epoch, or the
    half-cycle-subtracted bit flips; bit 1 when the half-cycle ambiguity is unresolved."""

    def change(k: int, msg: Any) -> None:
        for m in msg.meas:
            m.trkStat |= TRK_STAT_HALF_CYC if m.trkStat & TRK_STAT_CP_VALID else 0
            m.locktime = 5000 + 1000 * k
        by = {(m.gnssId, m.svId, m.reserved0): m for m in msg.meas}
        if k == 1:
            by[(0, 5, 0)].locktime = 0  # G05 L1: new lock
            by[(0, 12, 0)].locktime = 4000  # G12 L1: went down
            by[(2, 11, 0)].locktime = 300  # E11 E1: shorter than the 1 s since the last epoch
            by[(3, 13, 0)].trkStat |= TRK_STAT_SUB_HALF_CYC  # C13 B1I: half cycle subtracted (flips)
            by[(3, 29, 0)].trkStat &= ~TRK_STAT_HALF_CYC  # C29 B1I: half cycle unresolved

    d = _read(tmp_path, _messages_with(change)).data
    rows = d.epoch_slice(1)
    lli = {
        (str(d.sat[r]), code): int(d.lli[code][r])
        for r in range(rows.start, rows.stop)
        for code in ("L1C", "L2I")
    }
    assert lli[("G05", "L1C")] == 1
    assert lli[("G12", "L1C")] == 1
    assert lli[("E11", "L1C")] == 1
    assert lli[("C13", "L2I")] == 1
    assert lli[("C29", "L2I")] == 2
    assert lli[("J01", "L1C")] == 0
    r0 = d.epoch_slice(0)
    assert all(int(d.lli["L1C"][r]) == 0 for r in range(r0.start, r0.stop) if str(d.sat[r])[0] in "GJ")


def test_unknown_satellites_signals_and_repeats_are_left_out(tmp_path: Path) -> None:
    def change(k: int, msg: Any) -> None:
        if k == 0:
            msg.meas[0].gnssId = 4  # IMES
            glo = next(m for m in msg.meas if m.gnssId == 6)
            glo.svId = 255  # GLONASS slot not known yet
            msg.meas[1].reserved0 = 2  # GPS sigId 2: no such signal
            msg.meas.append(dataclasses.replace(msg.meas[4]))  # the same signal twice
            msg.numMeas = len(msg.meas)

    got = _read(tmp_path, _messages_with(change))
    why = sorted((x.what, x.reason) for x in got.dropped)
    assert why == [
        ("measurement", "gnssId without RINEX satellites (IMES or unknown)"),
        ("measurement", "repeats a signal of the satellite in the same message"),
        ("measurement", "svId outside the system's satellite numbers"),
        ("measurement", "unknown signal (gnssId, sigId)"),
    ]
    assert "R05" not in got.data.sat[got.data.epoch_slice(0)].tolist()
    assert got.data.n_epochs == len(TOWS)


def test_empty_messages_gaps_and_repeated_times_are_reported_and_every_message_accounted_for(
    tmp_path: Path,
) -> None:
    msgs = rawx_messages(small_obs())
    t_ns, last = msgs[-1]
    late = [(t_ns + 5 * 10**9, dataclasses.replace(last, rcvTOW=last.rcvTOW + 5.0))]  # a 5 s gap
    empty = dataclasses.replace(msgs[1][1], meas=[], numMeas=0)
    repeat = dataclasses.replace(msgs[2][1])
    msgs = [msgs[0], (msgs[1][0], empty), msgs[2], (msgs[2][0] + 1, repeat), msgs[3], *late]
    got = _read(tmp_path, msgs)
    d = got.data
    assert got.n_messages == 6 == d.n_epochs + len(d.unreadable)
    assert d.epoch_slice(1).stop == d.epoch_slice(1).start  # the empty message: an epoch without satellites
    (u,) = d.unreadable
    assert u.line == 4 and u.tow_s == TOWS[2]
    assert "message 4, week 2051 tow 45876.001: time repeats" in u.reason
    text = "\n".join(d.warnings)
    assert "/ublox/rxmraw: 1 message(s) without measurements" in text
    assert "(first: /ublox/rxmraw message 2, week 2051 tow 45874.997)" in text
    assert (
        "gap of 5.000 s after /ublox/rxmraw message 5, week 2051 tow 45876.998 (about 4 epoch(s) missing"
        in text
    )


def test_a_message_that_cannot_be_decoded_is_an_unreadable_epoch(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer

    ts = ublox_typestore()
    msgs = rawx_messages(small_obs())
    bag = tmp_path / "bad.bag"
    with Writer(bag) as w:
        conn = w.add_connection(DEFAULT_RAWX_TOPIC, RAWX_TYPE, typestore=ts)
        for k, (t_ns, msg) in enumerate(msgs):
            raw = bytes(ts.serialize_ros1(msg, RAWX_TYPE))
            w.write(conn, t_ns, raw[:20] if k == 2 else raw)
    d = read_rawx(bag).data
    assert d.n_epochs == 3
    (u,) = d.unreadable
    assert u.line == 3
    assert "/ublox/rxmraw message 3 (bag time 2019-04-28T12:44:" in u.reason and "cannot decode" in u.reason


def test_a_truncated_bag_gives_every_complete_message_and_says_where_it_ends(tmp_path: Path) -> None:
    src = small_obs()
    full = write_rawx_bag(tmp_path / "full.bag", src)
    raw = full.read_bytes()
    cut = tmp_path / "cut.bag"
    whole = read_rawx(full).data
    # cut inside the third message: the chunk of this small bag is uncompressed
    third = raw.find(np.float64(TOWS[2]).tobytes())
    cut.write_bytes(raw[: third + 200])
    got = read_rawx(cut)
    assert got.data.n_epochs == 2
    np.testing.assert_array_equal(got.data.tow_s, whole.tow_s[:2])
    text = "\n".join(got.data.warnings)
    assert "the bag index is cut off; 3 message(s) of /ublox/rxmraw read by scanning the file" in text
    assert "the recording ends there" in text
    assert [u.line for u in got.data.unreadable] == [3]


def test_bad_bags_raise_errors_naming_the_topic(tmp_path: Path) -> None:
    src = small_obs()
    with pytest.raises(
        InputFileError, match=r"nope\.bag: no such file or folder \(the bag with the GNSS measurements\)"
    ):
        read_rawx(tmp_path / "nope.bag")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(InputFileError, match=r"junk\.bag: cannot open the bag"):
        read_rawx(junk)
    other = write_rawx_bag(tmp_path / "other.bag", src, topic="/gps/rxmraw")
    with pytest.raises(
        InputFileError, match=r"no topic /ublox/rxmraw; RxmRAWX topics in the bag: /gps/rxmraw"
    ):
        read_rawx(other)
    ts = ublox_typestore(standard=True)
    text = ts.types["std_msgs/msg/String"](data="not raw GNSS")
    wrong = write_rawx_messages(
        tmp_path / "wrong.bag",
        [],
        "/gps/rxmraw",
        extra=[
            (
                10**18,
                DEFAULT_RAWX_TOPIC,
                "std_msgs/msg/String",
                bytes(ts.serialize_ros1(text, "std_msgs/msg/String")),
            )
        ],
    )
    with pytest.raises(
        InputFileError, match=r"topic /ublox/rxmraw carries std_msgs/msg/String, not ublox_msgs"
    ):
        read_rawx(wrong)
    with pytest.raises(InputFileError, match=r"wrong\.bag: no messages on topic /gps/rxmraw"):
        read_rawx(wrong, "/gps/rxmraw")
    from rosbags.rosbag1 import Writer

    other_only = tmp_path / "chatter.bag"
    with Writer(other_only) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        w.write(conn, 10**18, bytes(ts.serialize_ros1(text, "std_msgs/msg/String")))
    with pytest.raises(
        InputFileError, match=r"no topic /ublox/rxmraw; the bag has no RxmRAWX topic \(topics: /chatter\)"
    ):
        read_rawx(other_only)


def test_systems_keep_only_their_records(tmp_path: Path) -> None:
    bag = write_rawx_bag(tmp_path / "b.bag", small_obs())
    d = read_rawx(bag, systems="GC").data
    assert set(d.sat.astype("<U1").tolist()) == {"G", "C"}
    assert d.n_epochs == len(TOWS)


@pytest.mark.parametrize("scale", [1e-6, 1e-2, 1.0, 1e3, 1e5, 1e8])
def test_float32_dopplers_become_the_float64_of_their_shortest_decimal(scale: float) -> None:
    rng = np.random.default_rng(7)
    x32 = (rng.uniform(-1.0, 1.0, 20_000) * scale).astype(np.float32)
    np.testing.assert_array_equal(shortest_float64(x32), x32.astype(str).astype(np.float64))
    rinex = np.round(rng.uniform(-4000.0, 4000.0, 20_000), 3)  # 3 decimals survive float32 below 8192 Hz
    np.testing.assert_array_equal(shortest_float64(rinex.astype(np.float32)), rinex)


def test_receiver_clock_resets_are_counted_and_the_records_kept(tmp_path: Path) -> None:
    """A u-blox clock steered in whole milliseconds flags its jumps in recStat; code, phase and time tag jump
    together (the estimated clock takes them), so the records are read as they are and the jump is noted."""
    from skyfactor.experiments.datasets.ublox_msgs import REC_STAT_CLK_RESET

    def change(k: int, msg: Any) -> None:
        if k == 2:
            msg.recStat |= REC_STAT_CLK_RESET

    got = _read(tmp_path, _messages_with(change))
    assert got.clock_resets == (3,)
    assert_same_records(got.data, small_obs())
    assert any(
        "1 message(s) flag a receiver clock reset" in w and "first: message 3" in w for w in got.data.warnings
    )


def test_a_week_rollover_keeps_the_epochs_in_order_and_the_locks(tmp_path: Path) -> None:
    src = small_obs()
    tow = np.array([604798.997, 604799.997, 0.998, 1.997])
    week = np.array([2051, 2051, 2052, 2052])
    rolled = dataclasses.replace(src, week=week, tow_s=tow)
    got = read_rawx(write_rawx_bag(tmp_path / "w.bag", rolled))
    assert got.data.warnings == () and got.data.unreadable == ()
    assert_same_records(got.data, rolled)
