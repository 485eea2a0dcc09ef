"""RINEX 3 epochs: the data lines of a RINEX 3.02-3.05 observation file, read into an :class:`ObsReader`.

Each record line names its satellite, so a blank line cannot shift records; an epoch is usable when exactly the
announced number of records follows its header. A damaged epoch header, records without one, a wrong count or
a truncated final epoch make the epoch unreadable; the reader resynchronises on the next line that is (or looks
like a slightly damaged) epoch header. Events (flags 2-5) keep their special records; flag 4 may redefine the
observation types of the epochs that follow.
"""

from __future__ import annotations

import math
import re

from .rinex_obs_read import ObsReader, looks_like_header

__all__ = ["read_data3"]

_SAT3_RE = re.compile(rb"[GRECJIS ][ \d]\d")
"""The start of a RINEX 3 satellite record: system letter (or blank) and a two-digit PRN."""


def read_data3(rd: ObsReader, start: int) -> None:
    """Read the epochs of a RINEX 3 file from line index ``start`` (the first line after the header)."""
    lines = rd.lines
    n_lines = len(lines)
    allowed = None if rd.systems is None else {ord(s) for s in rd.systems}
    rd.layout_by_sys3 = {}
    default_sys = rd.system if rd.system != "M" else "G"
    unknown_reported: set[int] = set()
    rec_sat, rec_epoch, rec_line = rd.rec_sat, rd.rec_epoch, rd.rec_line
    sat_append, epoch_append, line_append = rec_sat.append, rec_epoch.append, rec_line.append
    i = start
    while i < n_lines:
        line = lines[i]
        ln = i + 1
        if not line.startswith(b">"):
            if not line.strip():
                i += 1
                continue
            j = _next_epoch3(rd, i + 1)
            if looks_like_header(line, 3):
                week, tow = rd.try_time(b">" + line[1:], 3)
                rd.bad_epoch(
                    ln,
                    week,
                    tow,
                    f"damaged epoch header {_show(line)}; skipped it and {j - i - 1} line(s)",
                )
            else:
                rd.problem(ln, f"{j - i} line(s) outside any epoch skipped (expected an epoch line '>')")
            i = j
            continue
        try:
            flag, n, week, tow = _parse_epoch3(rd, line)
        except ValueError as exc:
            j = _next_epoch3(rd, i + 1)
            wk, tw = rd.try_time(line, 3)
            rd.bad_epoch(
                ln,
                wk,
                tw,
                f"unreadable epoch header ({exc}); skipped it and {j - i - 1} line(s) after it",
            )
            i = j
            continue
        if flag >= 2:
            end = min(i + 1 + n, n_lines)
            k = i + 1
            if flag != 6:  # special records are free text (may even start with '>')
                k = end
            else:
                while k < end and not lines[k].startswith(b">"):
                    k += 1
            i = rd.take_event(i, k, flag, n, week, tow, _next_epoch3(rd, i + 1))
            continue
        assert week is not None and tow is not None
        # The records: every non-blank line up to the next epoch header (each names its satellite, so a
        # blank line cannot shift them); their number must be the one announced.
        end = i + 1 + n
        if (
            end <= n_lines
            and (end == n_lines or lines[end][:1] == b">")
            and _plain_records3(lines[i + 1 : end])
        ):
            # the usual layout: exactly the announced records, then the next epoch header (or the end)
            recs: range | list[int] = range(i + 1, end)
            k = end
        else:
            recs = []
            k = i + 1
            while k < n_lines:
                rec = lines[k]
                if rec.startswith(b">"):
                    break
                if rec.strip():
                    if rec[3:4] != b" " and looks_like_header(rec, 3):
                        break
                    recs.append(k)
                k += 1
        if len(recs) > n:
            recs = _split_extra3(rd, list(recs), n)
        if len(recs) != n:
            if k >= n_lines and len(recs) < n:
                why = f"file ends inside the epoch: {n} satellites announced, {len(recs)} read"
            elif len(recs) < n:
                why = f"epoch announces {n} satellites but only {len(recs)} records follow"
            else:
                why = f"epoch announces {n} satellites but {len(recs)} record lines follow"
            rd.bad_epoch(ln, week, tow, why)
            i = k
            continue
        nxt = k
        clock = rd.parse_clock(line[41:].decode("latin-1"), ln) if flag < 2 else math.nan
        e = rd.add_epoch(week, tow, flag, ln, clock)
        layout_by_sys = rd.layout_by_sys3
        for k in recs:
            rec = lines[k]
            if len(rec) < 3:
                rd.problem(k + 1, "satellite record too short; skipped")
                continue
            s = rec[0]
            if s == 32:
                s = ord(default_sys)
            if allowed is not None and s not in allowed:
                continue
            lay = layout_by_sys.get(s)
            if lay is None:
                letter = chr(s)
                if letter not in rd.obs_types:
                    if s not in unknown_reported:
                        unknown_reported.add(s)
                        rd.problem(
                            k + 1,
                            f"satellite {rec[:3].decode('latin-1')!r}: system {letter!r} has no "
                            "SYS / # / OBS TYPES in the header; its records are skipped",
                        )
                    continue
                lay = rd.new_layout(letter, rd.obs_types[letter])
                layout_by_sys[s] = lay
            w = lay.width
            body = rec[3 : 3 + w]
            lay.bodies.append(body if len(body) == w else body.ljust(w))
            lay.rows.append(len(rec_sat))
            sat_append(rec[:3])
            epoch_append(e)
            line_append(k + 1)
        i = nxt


def _plain_records3(block: list[bytes]) -> bool:
    """True when every line of ``block`` is a satellite record as the general loop of :func:`read_data3` takes
    it: not blank, not an epoch line ('>'), not a slightly damaged epoch header."""
    for rec in block:
        if rec[:1] == b">" or not rec.strip() or (rec[3:4] != b" " and looks_like_header(rec, 3)):
            return False
    return True


def _next_epoch3(rd: ObsReader, k: int) -> int:
    """Index of the first line from ``k`` that is (or looks like a damaged) RINEX 3 epoch header."""
    lines = rd.lines
    while k < len(lines) and not lines[k].startswith(b">") and not looks_like_header(lines[k], 3):
        k += 1
    return k


def _split_extra3(rd: ObsReader, recs: list[int], n: int) -> list[int]:
    """Record lines beyond the ``n`` an epoch announces: the epoch's own records when what follows is
    not records of the same epoch, else all of them (so the caller finds the count wrong).

    Lines without a satellite id are stray lines (reported, skipped). Two or more records repeating no
    satellite among themselves, after ``n`` records with distinct satellites, are the records of an
    epoch whose header was lost: an unreadable epoch without a time.
    """
    lines = rd.lines
    extra = recs[n:]
    if not any(_SAT3_RE.match(lines[q]) for q in extra):
        rd.problem(
            extra[0] + 1, f"{len(extra)} line(s) outside any epoch skipped (expected an epoch line '>')"
        )
        return recs[:n]
    ids_own = [lines[q][:3] for q in recs[:n]]
    ids_extra = [lines[q][:3] for q in extra]
    if (
        len(extra) >= 2
        and len(set(ids_own)) == n
        and len(set(ids_extra)) == len(extra)
        and all(_SAT3_RE.match(lines[q]) for q in extra)
    ):
        rd.bad_epoch(
            extra[0] + 1, None, None,
            f"{len(extra)} satellite record(s) without an epoch header (header line missing or damaged)",
        )  # fmt: skip
        return recs[:n]
    return recs


def _parse_epoch3(rd: ObsReader, line: bytes) -> tuple[int, int, int | None, float | None]:
    text = line.decode("latin-1")
    fl = text[31:32]
    if not fl.isdigit() or int(fl) > 6:
        raise ValueError(f"epoch flag {fl!r} is not 0-6")
    flag = int(fl)
    nsat_text = text[32:35].strip()
    if not nsat_text.isdigit():
        raise ValueError(f"number of satellites {nsat_text!r} is not a number")
    n = int(nsat_text)
    week: int | None = None
    tow: float | None = None
    fields = text[1:29]
    if flag < 2 or flag == 6 or fields.strip():
        try:
            y, mo, d, h, mi = (int(text[a:b]) for a, b in ((2, 6), (7, 9), (10, 12), (13, 15), (16, 18)))
        except ValueError:
            raise ValueError(f"date {text[2:18].strip()!r} is not numeric") from None
        week, tow = rd.gps_time(y, mo, d, h, mi, text[18:29])
    return flag, n, week, tow


def _show(line: bytes) -> str:
    return repr(line[:40].decode("latin-1").rstrip())
