"""The Model contract helpers: parameter validation and state serialization."""
import math
from pathlib import Path

import pytest

from truckassist.controller import ControllerParameters
from truckassist.driver import Driver
from truckassist.model import state_from_plain, state_to_plain, validate_parameters
from truckassist.vehicle import Truck, TruckParameters


def test_valid_defaults_have_no_problems():
    assert validate_parameters(TruckParameters()) == []


@pytest.mark.parametrize("params, expected", [
    (TruckParameters(wheelbase=-1.0), "parameter 'wheelbase' = -1 m is outside its valid range [0.5, 15]"),
    (TruckParameters(a=0.0), "parameter 'a' = 0 m is outside its valid range (0, 15]"),
    (ControllerParameters(w_y=1.0), "parameter 'w_y' = 1 is outside its valid range (0, 1)"),
    (ControllerParameters(w_x=0.0), "parameter 'w_x' = 0 is outside its valid range (0, 1)"),
    (TruckParameters(u0=math.nan), "parameter 'u0' = nan m/s is outside its valid range [0, inf)"),
])
def test_out_of_range_parameter_is_named(params, expected):
    assert validate_parameters(params) == [expected]


def test_a_parameter_bounded_only_above_is_checked_against_that_bound():
    from truckassist.model import quantity, record

    @record
    class Limits:
        ceiling: float = quantity(1.0, "m", "bounded above only", high=10.0)
        floor: float = quantity(1.0, "m", "bounded below only", low=0.0, low_open=True)

    assert validate_parameters(Limits()) == []
    assert validate_parameters(Limits(ceiling=-1e9)) == []
    assert validate_parameters(Limits(ceiling=12.0, floor=0.0)) == [
        "parameter 'ceiling' = 12 m is outside its valid range (-inf, 10]",
        "parameter 'floor' = 0 m is outside its valid range (0, inf)"]


def test_model_refuses_invalid_parameters():
    with pytest.raises(ValueError, match="'max_wheel_angle'"):
        Truck(TruckParameters(max_wheel_angle=2.0))


def test_state_round_trips_through_plain_types():
    driver = Driver()
    state = driver.initial_state()
    for k in range(30):
        state = driver.step(state, driver.Inputs(0.0, 0.0, 0.0, 20.0), k * 0.02, 0.02)
    plain = state_to_plain(state)
    assert state_from_plain(Driver.State, plain) == state


def test_the_fingerprint_of_the_core_tells_copies_apart_by_their_sources(tmp_path):
    import importlib.util
    import re
    import shutil

    import truckassist

    def fingerprint_of(folder):
        spec = importlib.util.spec_from_file_location(f"copy_{folder.name}", folder / "__init__.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.fingerprint()

    source = Path(truckassist.__file__).parent
    same, changed = tmp_path / "same", tmp_path / "changed"
    for copy in (same, changed):
        shutil.copytree(source, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (changed / "path.py").write_text((changed / "path.py").read_text() + "\n")
    assert re.fullmatch(r"[0-9a-f]{64}", truckassist.fingerprint())
    assert fingerprint_of(same) == truckassist.fingerprint() != fingerprint_of(changed)
    (same / "renamed.py").write_bytes(b"")   # a file more, of no content, is another core too
    assert fingerprint_of(same) != truckassist.fingerprint()


@pytest.mark.parametrize("value, kind", [(1.5, "Real"), (3, "Integer"), (True, "Boolean"), ("day", "String")])
def test_the_kind_of_a_value_is_its_fmi_type(value, kind):
    from truckassist.model import value_kind

    assert value_kind(value) == kind
