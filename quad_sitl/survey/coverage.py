"""Did the flight see every panel row, with the overlap asked for? From the log's CAM records.

Each CAM record (position, height above home, roll, pitch, yaw at the shutter) gives a
footprint: the four corner rays of the downward camera, turned by the vehicle's attitude and
cut with the ground plane. A panel row is a line; each footprint covers an interval of it.
Per row: the share of its length inside some footprint (coverage), and the front overlap of
consecutive pictures of the same flight line along it (the shared length over the shorter
interval). Side overlap: between neighbouring flight lines, 1 - spacing / footprint width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quad_sitl.errors import InputError
from quad_sitl.survey.plan import SurveyPlan, chord

COVERAGE_MIN = 0.999         # a row counts as covered when 99.9 % of its length is seen
OVERLAP_SLACK = 0.05         # wind and attitude move pictures: 5 points below the plan still pass


@dataclass(frozen=True)
class Shot:
    """One picture: where and how the camera looked (CAM record)."""
    time_s: float
    lat_deg: float
    lon_deg: float
    rel_alt_m: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float


def read_shots(path) -> list[Shot]:
    """The CAM records of a DataFlash log."""
    from pymavlink import DFReader

    try:
        log = DFReader.DFReader_binary(str(path), zero_time_base=True)
    except (OSError, ValueError) as exc:
        raise InputError(str(path), None, type(exc).__name__, "a readable DataFlash .bin log") from None
    shots = []
    while (m := log.recv_match(type="CAM")) is not None:
        shots.append(Shot(m.TimeUS * 1e-6, m.Lat, m.Lng, m.RelAlt, m.R, m.P, m.Y))
    if not shots:
        raise InputError(str(path), "CAM", 0, "CAM records (camera triggers in AUTO; LOG_BITMASK CAMERA bit)")
    return shots


def read_track(path) -> list[tuple[float, float]]:
    """(lat, lon) of the flight, from POS (the estimate) or else GPS records."""
    from pymavlink import DFReader

    log = DFReader.DFReader_binary(str(path), zero_time_base=True)
    track: dict[str, list[tuple[float, float]]] = {"POS": [], "GPS": []}
    while (m := log.recv_match(type=["POS", "GPS"])) is not None:
        if m.Lat != 0.0 or m.Lng != 0.0:
            track[m.get_type()].append((m.Lat, m.Lng))
    return track["POS"] or track["GPS"]


def footprint_ac(plan: SurveyPlan, shot: Shot) -> list[tuple[float, float]]:
    """The footprint's corners in the farm's row frame (a along, c across), metres."""
    s = plan.spec
    a_cam, c_cam = plan.frame.to_ac(shot.lat_deg, shot.lon_deg)
    r, p, y = (math.radians(v) for v in (shot.roll_deg, shot.pitch_deg, shot.yaw_deg))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    dcm = ((cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy),       # body FRD -> NED
           (cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy),
           (-sp, sr * cp, cr * cp))
    tx = math.tan(math.radians(s.fov_along_deg) / 2.0)
    ty = math.tan(math.radians(s.fov_cross_deg) / 2.0)
    (un, ue), (vn, ve) = plan.frame.along, plan.frame.across
    corners = []
    for bx, by in ((tx, ty), (-tx, ty), (-tx, -ty), (tx, -ty)):      # in order around the frame
        n, e, d = (row[0] * bx + row[1] * by + row[2] for row in dcm)
        if d <= 1e-3:       # a ray at or above the horizon never meets the ground
            return []
        k = max(shot.rel_alt_m, 0.0) / d
        corners.append((a_cam + k * (n * un + e * ue), c_cam + k * (n * vn + e * ve)))
    return corners


def _group_lines(plan: SurveyPlan, shots: list[Shot], prints) -> list[list[int]]:
    """Shots of one flight line: consecutive shots closer across than a quarter footprint."""
    groups: list[list[int]] = []
    last_c = None
    for i, shot in enumerate(shots):
        if not prints[i]:
            continue
        c = plan.frame.to_ac(shot.lat_deg, shot.lon_deg)[1]
        if last_c is None or abs(c - last_c) > 0.25 * plan.spec.footprint_cross_m:
            groups.append([])
        groups[-1].append(i)
        last_c = c
    return groups


def _union_length(intervals: list[tuple[float, float]]) -> float:
    total, end = 0.0, -math.inf
    for a0, a1 in sorted(intervals):
        if a1 > end:
            total += a1 - max(a0, end)
            end = a1
    return total


def coverage_report(plan: SurveyPlan, shots: list[Shot]) -> dict:
    prints = [footprint_ac(plan, s) for s in shots]
    groups = _group_lines(plan, shots, prints)
    want_front, want_side = plan.spec.front_overlap, plan.spec.side_overlap
    rows = []
    for row in plan.rows:
        per_line = []
        for g in groups:
            seen = []
            for i in g:
                span = chord(prints[i], row.c_m)
                if span is not None:
                    a0, a1 = max(span[0], row.a_start_m), min(span[1], row.a_end_m)
                    if a1 > a0:
                        seen.append((a0, a1))
            if seen:
                per_line.append(seen)
        covered = _union_length([iv for seen in per_line for iv in seen]) / row.length_m
        # the front overlap along the row, from the line that sees most of it
        best = sorted(max(per_line, key=_union_length, default=[]))
        fronts = [(min(a1, b1) - b0) / min(a1 - a0, b1 - b0)
                  for (a0, a1), (b0, b1) in zip(best, best[1:]) if min(a1 - a0, b1 - b0) > 0.0]
        front = min(fronts) if fronts else 0.0
        rows.append({"row": row.index, "length_m": round(row.length_m, 1),
                     "pictures": sum(len(seen) for seen in per_line),
                     "coverage": covered, "front_overlap_min": front,
                     "ok": covered >= COVERAGE_MIN and front >= want_front - OVERLAP_SLACK})
    centres = [sum(plan.frame.to_ac(shots[i].lat_deg, shots[i].lon_deg)[1] for i in g) / len(g) for g in groups]
    sides = [1.0 - abs(c1 - c0) / plan.spec.footprint_cross_m for c0, c1 in zip(centres, centres[1:])]
    side = min(sides) if sides else None
    side_ok = side is None or side >= want_side - OVERLAP_SLACK
    return {"pictures": len(shots), "lines_flown": len(groups), "lines_planned": len(plan.lines),
            "front_overlap_wanted": want_front, "side_overlap_wanted": want_side,
            "side_overlap_min": side, "rows": rows,
            "ok": bool(rows) and all(r["ok"] for r in rows) and side_ok and len(groups) >= len(plan.lines),
            "footprints": prints}
