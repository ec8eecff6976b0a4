"""The core's readers (track CSV files, replay traces) on generated and mutated input: a track, a trace, or
the core's own InputError; never anything else (hypothesis)."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from truckassist.driver import load_trace
from truckassist.model import InputError
from truckassist.tracks import load_track_csv

PROPERTIES = settings(max_examples=int(__import__("os").environ.get("PROPERTY_EXAMPLES", "80")), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

lines = st.lists(st.one_of(
    st.tuples(st.floats(width=64), st.floats(width=64)).map(lambda p: f"{p[0]!r},{p[1]!r}"),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)), max_size=12)


@PROPERTIES
@given(lines, st.booleans())
def test_any_track_file_gives_a_track_or_the_cores_error(tmp_path, rows, header):
    path = tmp_path / "road.csv"
    path.write_text(("x,y\n" if header else "") + "\n".join(rows), encoding="utf-8", errors="surrogatepass")
    try:
        track = load_track_csv(str(path))
    except InputError as e:
        assert "road.csv" in str(e)
    else:
        assert np.all(np.isfinite(track.points)) and track.length > 0.0


@PROPERTIES
@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-math.pi, math.pi), st.floats(0.5, 20.0),
       st.integers(5, 200))
def test_a_written_straight_track_reads_back_as_it_was(tmp_path, x0, y0, heading, spacing, n):
    s = np.arange(n) * spacing
    points = np.column_stack([x0 + s * math.cos(heading), y0 + s * math.sin(heading)])
    path = tmp_path / "road.csv"
    path.write_text("x,y\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in points))
    track = load_track_csv(str(path))
    assert track.points == pytest.approx(points, abs=1e-6 * (1.0 + abs(x0) + abs(y0) + n * spacing))
    assert track.length == pytest.approx((n - 1) * spacing, rel=1e-9)


@PROPERTIES
@given(st.lists(st.text(st.characters(blacklist_categories=("Cs",)), max_size=30), max_size=8))
def test_any_trace_file_gives_a_trace_or_the_cores_error(tmp_path, rows):
    path = tmp_path / f"trace{abs(hash(tuple(rows)))}.csv"
    path.write_text("time,head_yaw,steering_wheel_angle,speed\n" + "\n".join(rows), encoding="utf-8",
                    errors="surrogatepass")
    try:
        trace = load_trace(str(path))
    except InputError as e:
        assert path.name in str(e)
    else:
        assert trace.shape[1] == 4 and np.all(np.isfinite(trace)) and np.all(np.diff(trace[:, 0]) >= 0)
