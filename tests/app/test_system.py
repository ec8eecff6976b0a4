"""The application's description of the closed loop: registry, wiring, configuration, tracks."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from truckapp.build import FMUS
from truckapp.components import COMPONENTS, component, shared_parameters
from truckapp.system import CONNECTIONS, EVALUATION_ORDER, SystemConfig, simulate_system, track_values
from truckassist.controller import ControllerParameters
from truckassist.tracks import track_lane_width
from truckassist.vehicle import TruckParameters


def circle_points(radius, n):
    phi = np.arange(n) * 2.0 * math.pi / n
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def test_track_values_put_every_reader_of_the_path_on_the_road(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ring = circle_points(40.0, 90) + [10.0, 0.0]
    (tmp_path / "ring.csv").write_text("\n".join(f"{x},{y}" for x, y in np.vstack([ring, ring[:1]])))  # closed
    values = track_values("ring.csv")
    readers = {c.name for c in COMPONENTS if hasattr(c.model.Parameters(), "track")}
    assert readers == {"Driver", "Inattention", "AssistController"}
    assert {k for k in values if k.endswith(".track")} == {f"{name}.track" for name in readers}
    assert set(values.values()) >= {str(tmp_path / "ring.csv")}  # absolute: found from any working folder
    # rear axle on the first point (50, 0), heading along the circle there (counter-clockwise: +90 deg)
    assert float(values["TruckKinematics.x0"]) == pytest.approx(50.0)
    assert float(values["TruckKinematics.y0"]) == pytest.approx(0.0, abs=1e-12)
    assert float(values["TruckKinematics.theta0"]) == pytest.approx(math.pi / 2, abs=1e-9)


def test_track_values_give_an_opendrive_roads_lane_width_to_every_reader_of_it():
    road = Path(__file__).resolve().parents[1] / "data" / "opendrive" / "curves.xodr"   # its lane: 3.07 m wide
    values = track_values(str(road))
    readers = {c.name for c in COMPONENTS if hasattr(c.model.Parameters(), "lane_width")}
    assert readers and {k for k in values if k.endswith(".lane_width")} == {f"{name}.lane_width" for name in readers}
    assert [float(values[f"{name}.lane_width"]) for name in readers] == [track_lane_width(str(road))] * len(readers)
    assert track_lane_width(str(road)) == pytest.approx(3.07)
    assert values["Driver.track"] == str(road)
    built_in = track_values("day")   # by its name, and the lane's default width
    assert built_in["Driver.track"] == "day" and not any(k.endswith(".lane_width") for k in built_in)


@pytest.fixture(scope="module")
def short_run():
    return simulate_system(SystemConfig(), 0.1, 0.02)


def test_the_plain_loop_has_a_row_per_communication_point(short_run):
    assert short_run["time"] == pytest.approx(0.02 * np.arange(6), abs=1e-15)
    assert short_run.dtype["Inattention.warning"].kind == "b" and short_run.dtype["Inattention.warning_count"].kind == "i"


@pytest.mark.parametrize("name", [c.name for c in COMPONENTS])
def test_the_plain_loops_columns_have_the_types_of_the_outputs(short_run, name):
    kinds = {bool: "b", int: "i", float: "f"}
    fields = dataclasses.fields(component(name).model.Outputs)
    assert [short_run.dtype[f"{name}.{f.name}"].kind for f in fields] == [kinds[type(f.default)] for f in fields]


def test_the_evaluation_order_follows_from_the_models_feedthrough():
    position = {name: k for k, name in enumerate(EVALUATION_ORDER)}
    assert sorted(EVALUATION_ORDER) == sorted(c.name for c in COMPONENTS)
    for src, _, dst, inp in CONNECTIONS:
        if any(inp in inputs for inputs in component(dst).model.feedthrough.values()):
            assert position[src] < position[dst], (src, dst)
    # the controller's command reacts to the truck's pose, the driver and the inattention index at once
    assert position["AssistController"] > max(position[n] for n in ("TruckKinematics", "Driver", "Inattention"))


def test_the_build_list_and_the_system_config_come_from_the_registry():
    assert FMUS == {c.name: c.folder for c in COMPONENTS}
    config = SystemConfig(controller=ControllerParameters(w_y=0.2))
    assert config.controller.w_y == 0.2 and config.of("AssistController") is config.controller
    assert config.truck == TruckParameters()
    changed = config.replace(truck=TruckParameters(wheelbase=4.0))
    assert changed.truck.wheelbase == 4.0 and changed.controller.w_y == 0.2 and config.truck.wheelbase == 3.70
    with pytest.raises(TypeError, match="unknown component key"):
        SystemConfig(trailer=TruckParameters())
    assert config == SystemConfig(controller=ControllerParameters(w_y=0.2)) and config != changed and config != 1
    assert hash(config) == hash(SystemConfig(controller=ControllerParameters(w_y=0.2))) != hash(changed)
    assert repr(config).startswith("SystemConfig(") and "controller=ControllerParameters(" in repr(config)
    assert eval(repr(config), {"SystemConfig": SystemConfig, **{type(config.of(c.name)).__name__: type(config.of(c.name))
                                                                 for c in COMPONENTS}}) == config


def test_the_facts_several_components_read_are_found_from_their_parameters():
    shared = shared_parameters()
    assert shared["track"] == ("Driver", "Inattention", "AssistController")
    assert shared["wheelbase"] == ("Driver", "TruckKinematics")
    assert set(shared) == {"track", "lane_width", "wheelbase", "steering_ratio", "max_wheel_angle", "eye_offset", "a"}
