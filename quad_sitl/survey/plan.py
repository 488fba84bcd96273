"""Solar-farm survey planning: panel rows, camera footprints and a lawnmower mission.

The farm is a convex polygon of corners (lat, lon), with its panel rows parallel to the first
edge (corner 1 -> corner 2) at ``row_pitch_m`` centre to centre, the first half a pitch inside
that edge. The camera looks straight down from the body (no gimbal), its long side across the
track. Flight lines run along the rows, spaced so that neighbouring footprints overlap by
``side_overlap``; along a line the camera fires every ``trigger_dist_m`` so that consecutive
footprints overlap by ``front_overlap`` even when the two pictures lean apart by
``tilt_margin_deg`` each (wind and turbulence tilt the vehicle; the camera has no gimbal). Each line is extended by half a footprint at both
ends, so the first and last pictures of a row still hold the row's end.

The mission is what Mission Planner's survey grid writes: take off, set the speed, then per
line WAYPOINT(start), DO_SET_CAM_TRIGG_DIST(d), WAYPOINT(end), DO_SET_CAM_TRIGG_DIST(0)
(a DO item runs when the NAV item before it is reached), and RTL at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.errors import InputError
from quad_sitl.geo import latlon_from_ne, ne_from_latlon

C = mavlink2
CAMERA_FILE = Path(__file__).with_name("data") / "thermal_camera.toml"


def _load_camera() -> dict[str, float]:
    try:
        import tomllib
    except ModuleNotFoundError:          # Python 3.10
        import tomli as tomllib  # type: ignore
    with open(CAMERA_FILE, "rb") as f:
        data = tomllib.load(f)
    return {k: float(data[k]["value"]) for k in ("fov_cross_deg", "fov_along_deg")}


DEFAULT_CAMERA = _load_camera()


@dataclass(frozen=True)
class SurveySpec:
    """What the planner takes; every length in metres, angles in degrees, overlaps 0..1."""
    corners: tuple[tuple[float, float], ...]        # (lat_deg, lon_deg), in order around the farm
    row_pitch_m: float
    alt_m: float                                     # above home
    fov_cross_deg: float = DEFAULT_CAMERA["fov_cross_deg"]
    fov_along_deg: float = DEFAULT_CAMERA["fov_along_deg"]
    front_overlap: float = 0.7
    side_overlap: float = 0.6
    speed_m_s: float = 4.0
    tilt_margin_deg: float = 1.5                     # attitude the pictures may be taken at
    source: str = "survey"                           # where the spec came from, for errors

    def __post_init__(self):
        check = _Checker(self.source)
        if len(self.corners) < 3:
            raise InputError(self.source, "corners", len(self.corners), "at least 3 corners (lat, lon)")
        for i, (lat, lon) in enumerate(self.corners):
            check.range(f"corners[{i}].lat", lat, -90.0, 90.0)
            check.range(f"corners[{i}].lon", lon, -180.0, 180.0)
        check.range("row_pitch_m", self.row_pitch_m, 0.5, 100.0)
        check.range("alt_m", self.alt_m, 2.0, 120.0)
        check.range("fov_cross_deg", self.fov_cross_deg, 1.0, 150.0)
        check.range("fov_along_deg", self.fov_along_deg, 1.0, 150.0)
        check.range("front_overlap", self.front_overlap, 0.0, 0.95)
        check.range("side_overlap", self.side_overlap, 0.0, 0.95)
        check.range("speed_m_s", self.speed_m_s, 0.5, 20.0)
        check.range("tilt_margin_deg", self.tilt_margin_deg, 0.0, 15.0)

    @property
    def footprint_cross_m(self) -> float:
        return 2.0 * self.alt_m * math.tan(math.radians(self.fov_cross_deg) / 2.0)

    @property
    def footprint_along_m(self) -> float:
        return 2.0 * self.alt_m * math.tan(math.radians(self.fov_along_deg) / 2.0)

    @property
    def tilt_shift_m(self) -> float:
        """How far a picture moves on the ground when taken at ``tilt_margin_deg``."""
        return self.alt_m * math.tan(math.radians(self.tilt_margin_deg))

    @property
    def trigger_dist_m(self) -> float:
        """Spacing for the front overlap even when two pictures lean apart by the margin."""
        return max(self.footprint_along_m * (1.0 - self.front_overlap) - 2.0 * self.tilt_shift_m,
                   0.05 * self.footprint_along_m)

    @property
    def line_spacing_m(self) -> float:
        return self.footprint_cross_m * (1.0 - self.side_overlap)


class _Checker:
    def __init__(self, source: str):
        self.source = source

    def range(self, key: str, value: float, lo: float, hi: float) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
            raise InputError(self.source, key, value, f"a number in [{lo}, {hi}]")


@dataclass(frozen=True)
class FarmFrame:
    """Row-aligned local coordinates: ``a`` along the rows from corner 1, ``c`` across, into the farm."""
    lat0_deg: float
    lon0_deg: float
    along: tuple[float, float]       # unit vector (north, east) along the rows
    across: tuple[float, float]      # unit vector (north, east) across, pointing into the farm

    def to_ac(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n, e = ne_from_latlon(self.lat0_deg, self.lon0_deg, lat_deg, lon_deg)
        return n * self.along[0] + e * self.along[1], n * self.across[0] + e * self.across[1]

    def to_latlon(self, a_m: float, c_m: float) -> tuple[float, float]:
        n = a_m * self.along[0] + c_m * self.across[0]
        e = a_m * self.along[1] + c_m * self.across[1]
        return latlon_from_ne(self.lat0_deg, self.lon0_deg, n, e)


@dataclass(frozen=True)
class PanelRow:
    index: int
    c_m: float               # across-row position of the row's centre line
    a_start_m: float
    a_end_m: float

    @property
    def length_m(self) -> float:
        return self.a_end_m - self.a_start_m


@dataclass(frozen=True)
class FlightLine:
    c_m: float
    a_start_m: float         # where the camera starts (the line's first waypoint)
    a_end_m: float


@dataclass
class SurveyPlan:
    spec: SurveySpec
    frame: FarmFrame
    polygon_ac: list[tuple[float, float]]
    rows: list[PanelRow]
    lines: list[FlightLine]
    items: list[dict] = field(default_factory=list)   # items 1.. as MISSION_ITEM_INT fields (home is 0)

    @property
    def track_length_m(self) -> float:
        pts = [(ln.a_start_m, ln.c_m) if i % 2 == 0 else (ln.a_end_m, ln.c_m) for i, ln in enumerate(self.lines)]
        ends = [(ln.a_end_m, ln.c_m) if i % 2 == 0 else (ln.a_start_m, ln.c_m) for i, ln in enumerate(self.lines)]
        total = sum(abs(ln.a_end_m - ln.a_start_m) for ln in self.lines)
        total += sum(math.dist(ends[i], pts[i + 1]) for i in range(len(self.lines) - 1))
        return total

    def summary(self) -> dict:
        s = self.spec
        return {"rows": len(self.rows), "lines": len(self.lines), "items": len(self.items),
                "footprint_cross_m": round(s.footprint_cross_m, 2),
                "footprint_along_m": round(s.footprint_along_m, 2),
                "line_spacing_m": round(s.line_spacing_m, 2), "trigger_dist_m": round(s.trigger_dist_m, 2),
                "track_length_m": round(self.track_length_m, 1),
                "survey_time_s": round(self.track_length_m / s.speed_m_s, 1),
                "photos": sum(int(abs(ln.a_end_m - ln.a_start_m) // s.trigger_dist_m) + 1 for ln in self.lines)}


def farm_frame(spec: SurveySpec) -> tuple[FarmFrame, list[tuple[float, float]]]:
    lat0, lon0 = spec.corners[0]
    ne = [ne_from_latlon(lat0, lon0, lat, lon) for lat, lon in spec.corners]
    dn, de = ne[1][0] - ne[0][0], ne[1][1] - ne[0][1]
    edge = math.hypot(dn, de)
    if edge < 1.0:
        raise InputError(spec.source, "corners[1]", spec.corners[1], "a corner at least 1 m from corners[0]")
    along = (dn / edge, de / edge)
    across = (-along[1], along[0])
    cn = sum(p[0] for p in ne) / len(ne)
    ce = sum(p[1] for p in ne) / len(ne)
    if cn * across[0] + ce * across[1] < 0.0:      # point across into the farm
        across = (-across[0], -across[1])
    frame = FarmFrame(lat0, lon0, along, across)
    poly = [(n * along[0] + e * along[1], n * across[0] + e * across[1]) for n, e in ne]
    _require_convex(poly, spec)
    return frame, poly


def _require_convex(poly: list[tuple[float, float]], spec: SurveySpec) -> None:
    signs = set()
    for i in range(len(poly)):
        (x0, y0), (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % len(poly)], poly[(i + 2) % len(poly)]
        cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
        if abs(cross) > 1e-6:
            signs.add(cross > 0)
    if len(signs) != 1:
        raise InputError(spec.source, "corners", [list(c) for c in spec.corners],
                         "the corners of a convex polygon, in order around the farm")


def chord(poly: list[tuple[float, float]], c_m: float) -> tuple[float, float] | None:
    """The along-row interval [a0, a1] where the line c = c_m crosses the convex polygon."""
    hits = []
    for i in range(len(poly)):
        (a0, c0), (a1, c1) = poly[i], poly[(i + 1) % len(poly)]
        if (c0 - c_m) * (c1 - c_m) <= 0.0 and c0 != c1:
            hits.append(a0 + (c_m - c0) / (c1 - c0) * (a1 - a0))
    return (min(hits), max(hits)) if len(hits) >= 2 else None


def panel_rows(spec: SurveySpec, poly: list[tuple[float, float]]) -> list[PanelRow]:
    width = max(c for _, c in poly)
    rows, k = [], 0
    while (c := spec.row_pitch_m * (k + 0.5)) <= width - 0.5 * spec.row_pitch_m + 1e-9:
        span = chord(poly, c)
        if span is not None and span[1] - span[0] > 0.0:
            rows.append(PanelRow(len(rows) + 1, c, span[0], span[1]))
        k += 1
    if not rows:
        raise InputError(spec.source, "row_pitch_m", spec.row_pitch_m,
                         f"a pitch that fits at least one row into the farm's {width:.1f} m width")
    return rows


def flight_lines(spec: SurveySpec, rows: list[PanelRow]) -> list[FlightLine]:
    first, last = rows[0].c_m, rows[-1].c_m
    span = last - first
    w, s = spec.footprint_cross_m, spec.line_spacing_m
    n = 1 if span <= w * 0.999 else math.ceil((span - w * 0.999) / s) + 1
    mid = 0.5 * (first + last)
    lines = []
    for i in range(n):
        c = mid + (i - 0.5 * (n - 1)) * s
        seen = [r for r in rows if abs(r.c_m - c) <= 0.5 * w]
        if not seen:
            continue
        lead = 0.5 * spec.footprint_along_m
        lines.append(FlightLine(c, min(r.a_start_m for r in seen) - lead, max(r.a_end_m for r in seen) + lead))
    return lines


def _item(command: int, lat: float = 0.0, lon: float = 0.0, alt: float = 0.0, p1: float = 0.0,
          p2: float = 0.0, p3: float = 0.0, p4: float = 0.0) -> dict:
    return {"frame": C.MAV_FRAME_GLOBAL_RELATIVE_ALT, "command": command, "current": 0, "autocontinue": 1,
            "param1": p1, "param2": p2, "param3": p3, "param4": p4,
            "x": int(round(lat * 1e7)), "y": int(round(lon * 1e7)), "z": alt}


def mission_items(spec: SurveySpec, frame: FarmFrame, lines: list[FlightLine]) -> list[dict]:
    items = [_item(C.MAV_CMD_NAV_TAKEOFF, alt=spec.alt_m),
             _item(C.MAV_CMD_DO_CHANGE_SPEED, p1=1.0, p2=spec.speed_m_s, p3=-1.0)]   # 1 = ground speed
    for i, ln in enumerate(lines):
        a0, a1 = (ln.a_start_m, ln.a_end_m) if i % 2 == 0 else (ln.a_end_m, ln.a_start_m)
        items.append(_item(C.MAV_CMD_NAV_WAYPOINT, *frame.to_latlon(a0, ln.c_m), spec.alt_m))
        # p3 = 1: take the first picture at once (MAV_CMD_DO_SET_CAM_TRIGG_DIST "trigger")
        items.append(_item(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p1=spec.trigger_dist_m, p3=1.0))
        items.append(_item(C.MAV_CMD_NAV_WAYPOINT, *frame.to_latlon(a1, ln.c_m), spec.alt_m))
        items.append(_item(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p1=0.0))
    items.append(_item(C.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    return items


def plan_survey(spec: SurveySpec) -> SurveyPlan:
    frame, poly = farm_frame(spec)
    rows = panel_rows(spec, poly)
    lines = flight_lines(spec, rows)
    return SurveyPlan(spec, frame, poly, rows, lines, mission_items(spec, frame, lines))


SPEC_KEYS = ("corners", "row_pitch_m", "alt_m", "fov_cross_deg", "fov_along_deg", "front_overlap",
             "side_overlap", "speed_m_s", "tilt_margin_deg")


def load_spec(path, overrides: dict | None = None) -> SurveySpec:
    """A farm file (TOML with the SurveySpec keys at top level), then ``overrides`` on top."""
    try:
        import tomllib
    except ModuleNotFoundError:          # Python 3.10
        import tomli as tomllib  # type: ignore
    data: dict = {}
    source = "survey options"
    if path is not None:
        source = str(path)
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except OSError as exc:
            raise InputError(source, None, exc.strerror, "a readable farm file (TOML)") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(source, None, str(exc), "valid TOML") from None
    data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    for key in data:
        if key not in SPEC_KEYS:
            raise InputError(source, key, data[key], "one of " + ", ".join(SPEC_KEYS))
    for key in ("corners", "row_pitch_m", "alt_m"):
        if key not in data:
            raise InputError(source, key, None, "a value (missing)")
    corners = data["corners"]
    if not isinstance(corners, (list, tuple)) or not all(
            isinstance(c, (list, tuple)) and len(c) == 2 for c in corners):
        raise InputError(source, "corners", corners, "a list of [lat_deg, lon_deg] pairs")
    data["corners"] = tuple((c[0], c[1]) for c in corners)
    return SurveySpec(**data, source=source)
