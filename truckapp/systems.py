"""The project's SSP systems: ``ssp_models/*.ssd`` and their ``parameters/*.ssv``.

They are written from the application's description of the closed loop
(:mod:`truckapp.components`, :mod:`truckapp.system`: components, connections, scenarios), so
the SSP files, the FMUs and the plain-Python reference cannot drift apart; a test fails while
the files in ``ssp_models/`` differ from what ``python -m truckapp.systems`` writes. The
build also packs each system as ``build/ssp/<name>.ssp`` (SystemStructure.ssd at
the root, FMUs and parameter files under ``resources/``).

Every component has exactly one parameter binding (libcosim applies only the first
binding of a component).
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from orchestrator.ssp import (Component, Connection, Connector, DefaultExperiment, Parameter, ParameterBinding,
                              ParameterSet, SystemStructure, Unit, pack_ssp, write_ssd, write_ssv)
from truckassist.model import UNITS, value_kind

from .build import DEFAULT_OUT, ROOT, build_fmus
from .components import COMPONENTS, component
from .system import CONNECTIONS, SCENARIOS, Scenario

SSP_MODELS = ROOT / "ssp_models"
SSP_OUT = ROOT / "build" / "ssp"

__all__ = ["system_structure", "structure_for", "parameter_file", "write_systems", "pack_systems", "SSP_MODELS", "SSP_OUT"]


def _scene(scenario: Scenario) -> str:
    return scenario.config.inattention.track


def parameter_file(name: str, scenario: Scenario) -> str:
    """Name of the ``.ssv`` file of a component in a scenario (shared where they agree)."""
    short = component(name).key
    if name in ("TruckKinematics", "SteeringFeedback"):
        return f"{short}.ssv"
    suffix = "" if name != "AssistController" or scenario.config.controller.assist_enabled else "_off"
    return f"{short}_{_scene(scenario)}{suffix}.ssv"


def _unit_definitions(names) -> tuple[Unit, ...]:
    """SSP definitions of the units used, from the core's table (the one the FMUs' model descriptions use)."""
    return tuple(Unit(n, tuple(sorted(UNITS[n][0].items()))) for n in sorted(set(names)) if n)


def _parameter_set(name: str, scenario: Scenario) -> ParameterSet:
    params = scenario.config.of(name)
    parameters = tuple(Parameter(f.name, value_kind(f.default), getattr(params, f.name), f.metadata.get("unit"))
                       for f in dataclasses.fields(params))
    return ParameterSet(component(name).key, parameters, units=_unit_definitions(
        p.unit for p in parameters if p.type == "Real"))


def _connectors(name: str) -> tuple[Connector, ...]:
    model = component(name).model
    return tuple(Connector(f.name, kind, value_kind(f.default), f.metadata.get("unit"))
                 for kind, fields_of in (("input", model.Inputs), ("output", model.Outputs))
                 for f in dataclasses.fields(fields_of))


def system_structure(name: str) -> SystemStructure:
    """The SSD of one scenario; FMU sources point from ``ssp_models/`` to ``build/fmus/``."""
    scenario = SCENARIOS[name]
    return _structure(name, scenario, lambda c: f"parameters/{parameter_file(c, scenario)}")


def _structure(name: str, scenario: Scenario, source_of, forced: dict[str, float] | None = None) -> SystemStructure:
    forced = forced or {}
    fmu_dir = Path("..") / DEFAULT_OUT.relative_to(ROOT)
    components = []
    for spec in COMPONENTS:
        c = spec.name
        parameter_set = _parameter_set(c, scenario)
        extra = tuple(Parameter(k.split(".", 1)[1], "Real", float(v)) for k, v in forced.items() if k.startswith(c + "."))
        if extra:
            parameter_set = dataclasses.replace(parameter_set, parameters=parameter_set.parameters + extra)
        components.append(Component(c, (fmu_dir / f"{c}.fmu").as_posix(), _connectors(c),
                                    (ParameterBinding(parameter_set, source_of(c)),)))
    connections = tuple(Connection(*k) for k in CONNECTIONS if f"{k[2]}.{k[3]}" not in forced)
    units = _unit_definitions(k.unit for c in components for k in c.connectors if k.type == "Real")
    return SystemStructure(name, "TruckAssist", tuple(components), connections, (),
                           DefaultExperiment(0.0, scenario.stop_time, scenario.step), None, scenario.description, units)


def structure_for(name: str, scenario: Scenario, forced: dict[str, float] | None = None) -> SystemStructure:
    """An SSP system of the closed loop for any scenario, held in memory with inline
    parameter values; ``forced`` inputs are unconnected and set to constants."""
    structure = _structure(name, scenario, lambda c: None, forced)
    return dataclasses.replace(structure, path=SSP_MODELS / f"{name}.ssd")


def write_systems(target: Path = SSP_MODELS) -> list[Path]:
    """Write every scenario's SSD and the parameter files they bind; returns the files written."""
    written, contents = [], {}
    for name in SCENARIOS:
        structure = system_structure(name)
        written.append(write_ssd(structure, Path(target) / f"{name}.ssd"))
        for c in structure.components:
            binding = c.bindings[0]
            previous = contents.setdefault(binding.source, binding.parameter_set)
            if previous != binding.parameter_set:
                raise ValueError(f"{binding.source}: two scenarios need different values in one file")
    for source, parameter_set in contents.items():
        written.append(write_ssv(parameter_set, Path(target) / source))
    return written


def pack_systems(out_dir: Path = SSP_OUT) -> dict[str, Path]:
    """Build the FMUs and pack every system of ``ssp_models/`` as an ``.ssp`` archive."""
    build_fmus()
    return {name: pack_ssp(SSP_MODELS / f"{name}.ssd", Path(out_dir) / f"{name}.ssp") for name in SCENARIOS}


def main(argv=None) -> int:
    for path in write_systems():
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
