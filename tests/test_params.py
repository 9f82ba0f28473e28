"""The one parameter table: names, docs generated from it, refusals that keep the old value."""
import math
from pathlib import Path

import pytest

from autopilot.params import BY_NAME, TABLE, ParamError, Params, markdown_table


def test_names_unique_short_and_documented():
    assert len({p.name for p in TABLE}) == len(TABLE)
    for p in TABLE:
        assert len(p.name) <= 16 and p.description and p.min <= p.default <= p.max, p.name


def test_docs_are_generated_from_the_table():
    doc = Path(__file__).resolve().parent.parent / "docs" / "parameters.md"
    assert doc.read_text() == markdown_table(), "run `uav-gcs params-doc` to regenerate docs/parameters.md"


def test_arduplane_names_where_the_meaning_is_the_same():
    for name in ("WP_RADIUS", "WP_LOITER_RAD", "RTL_ALTITUDE", "AIRSPEED_CRUISE", "AIRSPEED_MIN",
                 "FS_GCS_ENABL", "FS_LONG_ACTN", "BATT_LOW_VOLT", "PTCH_RATE_P", "RLL_RATE_P", "TRIM_THROTTLE"):
        assert name in BY_NAME


@pytest.mark.parametrize("name, value, why", [
    ("WP_RADIUS", -1, "outside"), ("WP_RADIUS", math.nan, "not finite"), ("FS_GCS_ENABL", 0.5, "integer"),
    ("NO_SUCH_PARAM", 1, "unknown"), ("WP_RADIUS", "x", "not a number"),
])
def test_refused_set_keeps_the_old_value(name, value, why):
    p = Params()
    before = p.as_dict()
    with pytest.raises(ParamError, match=why):
        p.set(name, value)
    assert p.as_dict() == before and p.version == 0


def test_si_conversion_happens_in_one_place():
    p = Params()
    assert p.si("ROLL_LIMIT_DEG") == pytest.approx(math.radians(p["ROLL_LIMIT_DEG"]))
    assert p.si("THR_MAX") == pytest.approx(1.0)
    p.set("WP_RADIUS", 35)
    assert p["WP_RADIUS"] == 35 and p.version == 1
