"""Every published parameter has ArduCopter 4.5.7's name and default, or a listed reason.

Reads ../shared/ardupilot-sitl/params-ArduCopter-4.5.7-sx1.parm (what 4.5.7 SITL publishes after
booting with copter.parm); skips when it is absent. The exceptions live in one table,
mavlink_defs/params/ardupilot_457.py, rendered into docs/params.md.
"""

from __future__ import annotations

import struct
from fnmatch import fnmatchcase
from pathlib import Path

import pytest

from mavlink_defs.params import BY_NAME, GROUPS, PARAMS
from mavlink_defs.params.ardupilot_457 import ARDUPILOT_457_PARAM_COUNT, DIFFERENCES, difference_for

REF = Path(__file__).resolve().parent.parent.parent / "shared" / "ardupilot-sitl" / "params-ArduCopter-4.5.7-sx1.parm"


# what a booted vehicle publishes: the groups behind an ENABLE that is 0 are hidden, in 4.5.7's
# list too (tests/test_harmonic_notch.py meets INS_HNTCH_* against the binary once enabled)
PUBLISHED = tuple(p for p in PARAMS if not p.enabled_by or BY_NAME[p.enabled_by].default != 0)


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


@pytest.fixture(scope="module")
def ref() -> dict[str, float]:
    if not REF.exists():
        pytest.skip(f"{REF} not found (the ArduPilot 4.5.7 reference list lives outside the repo)")
    out = {}
    for line in REF.read_text().splitlines():
        parts = line.split()
        if len(parts) >= 2 and not line.startswith("#"):
            out[parts[0]] = float(parts[1])
    return out


def test_reference_count(ref):
    assert len(ref) == ARDUPILOT_457_PARAM_COUNT


def test_every_name_in_457_or_listed(ref):
    unexplained = [p.name for p in PUBLISHED if p.name not in ref and difference_for(p.name, "absent") is None]
    assert unexplained == []


def test_every_default_as_457_or_listed(ref):
    bad = [(p.name, p.default, ref[p.name]) for p in PUBLISHED
           if p.name in ref and _f32(p.default) != _f32(ref[p.name]) and difference_for(p.name, "default") is None]
    assert bad == []


def test_no_stale_exception(ref):
    """Each row matches at least one parameter that really differs in that way."""
    for d in DIFFERENCES:
        if d.kind == "live":        # met only by a running 4.5.7 (test_ardupilot_conformance.py)
            continue
        if d.kind == "absent":
            hits = [p.name for p in PUBLISHED if fnmatchcase(p.name, d.pattern) and p.name not in ref]
        else:
            hits = [p.name for p in PUBLISHED if fnmatchcase(p.name, d.pattern) and p.name in ref
                    and _f32(p.default) != _f32(ref[p.name])]
        assert hits, f"{d.pattern} ({d.kind}) matches no real difference"


def test_counts(ref, capsys):
    """The figure: how many of ArduPilot's parameters we publish, per group prefix."""
    ours = {p.name for p in PUBLISHED}
    shared = ours & set(ref)
    assert len(shared) >= 640                        # grows as groups are added, never shrinks silently
    assert len(ours) == len(PUBLISHED)
    with capsys.disabled():
        print(f"\nparams: quad_sitl publishes {len(PUBLISHED)}, ArduCopter 4.5.7 SITL {len(ref)}, "
              f"{len(shared)} names shared, {len(ours - set(ref))} ours only")


@pytest.mark.parametrize("prefix,count", [("SERVO", 16 * 5), ("RC", 16 * 6), ("SERIAL", 2 + 7 * 3)])
def test_numbered_groups_complete(ref, prefix, count):
    """The numbered groups are whole: every SERVOn_/RCn_/SERIALn_ row of 4.5.7 is published."""
    import re
    pat = re.compile(rf"^{prefix}\d+_")
    theirs = {n for n in ref if pat.match(n)}
    ours = {p.name for p in PARAMS if pat.match(p.name)}
    assert len(theirs) == count
    assert ours == theirs


def test_screen_only_rows_documented():
    """A row that only exists for a ground station's screen says so in its doc (rendered *(screen)*)."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
    try:
        from gen_param_docs import render
    finally:
        sys.path.pop(0)
    text = render()
    screen = [p for _, group in GROUPS for p in group if p.screen]
    assert screen, "no screen-only rows"
    for p in screen:
        row = next(line for line in text.splitlines() if line.startswith(f"| `{p.name}` | {p.type} |"))
        assert "GCS screen only" in row
