"""The project's SSP systems: ``ssp_models/*.ssd`` and their ``parameters/*.ssv``.

They are written from the application's description of the closed loop
(:mod:`truckapp.components`, :mod:`truckapp.system`: components, connections, scenarios), so
the SSP files, the FMUs and the plain-Python reference cannot drift apart; a test fails while
the files in ``ssp_models/`` differ from what ``python -m truckapp.systems`` writes.

Each fact is written once. What several components read (the road and the truck's
geometry: :func:`truckapp.components.shared_parameters`) is a parameter connector of the
system, connected to every component that reads it, and bound at the system's level:
``parameters/shared.ssv`` holds what every scenario shares, ``parameters/shared_<scene>.ssv``
what differs by scene (the track). Each component has one binding with the rest of its
parameters. A parameter file is named by what its values depend on: ``driver.ssv`` (the same
everywhere), ``inattention_day.ssv`` (by scene), ``controller_unassisted.ssv`` (by variant).

The build packs each system as ``build/ssp/<name>.ssp``, and, for tools that read one level
only (libcosim applies neither system connectors nor system bindings), as the flat
``build/ssp/<name>.flat.ssp``: the same FMUs, connections and start values in one system.
``build/ssp/fmi3/<name>.ssd`` (packed as ``build/ssp/<name>.fmi3.ssp``) is each system on the
FMI 3.0 FMUs of ``build/fmus3/``: the same file but for the components' sources.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from orchestrator.ssp import (Component, Connection, Connector, DefaultExperiment, Parameter, ParameterBinding,
                              ParameterSet, System, SystemStructure, Unit, read_system)
from orchestrator.ssp_writer import pack_ssp, write_flat_ssd, write_ssd, write_ssv
from truckassist.model import UNITS, value_kind

from .build import DEFAULT_OUT, DEFAULT_OUT3, ROOT, build_fmus
from .components import COMPONENTS, component, shared_parameters
from .system import CONNECTIONS, SCENARIOS, Scenario

SSP_MODELS = ROOT / "ssp_models"
SSP_OUT = ROOT / "build" / "ssp"
SYSTEM_NAME = "TruckAssist"

__all__ = ["system_structure", "structure_for", "write_systems", "pack_systems", "shared_values", "SSP_MODELS", "SSP_OUT",
           "SYSTEM_NAME", "fmi3_systems"]


def _unit_definitions(names) -> tuple[Unit, ...]:
    """SSP definitions of the units used, from the core's table (the one the FMUs' model descriptions use)."""
    return tuple(Unit.from_base(n, UNITS[n][0]) for n in sorted({n for n in names if n}))


def _parameter(f, value) -> Parameter:
    return Parameter(f.name, value_kind(f.default), value, f.metadata.get("unit"))


def shared_values(scenario: Scenario) -> dict[str, Parameter]:
    """The value of every shared parameter in a scenario, the same in every component that reads it.

    Raises
    ------
    ValueError
        When two components of the scenario disagree on a shared fact.
    """
    values: dict[str, Parameter] = {}
    for name, owners in shared_parameters().items():
        seen = {}
        for owner in owners:
            f = next(f for f in dataclasses.fields(component(owner).model.Parameters) if f.name == name)
            seen[owner] = _parameter(f, getattr(scenario.config.of(owner), name))
        if len({p.value for p in seen.values()}) > 1:
            raise ValueError(f"the components disagree on '{name}': "
                             + ", ".join(f"{o} {p.value!r}" for o, p in seen.items()))
        values[name] = next(iter(seen.values()))
    return values


def _component_set(name: str, scenario: Scenario) -> ParameterSet:
    shared = shared_parameters()
    params = scenario.config.of(name)
    parameters = tuple(_parameter(f, getattr(params, f.name)) for f in dataclasses.fields(params) if f.name not in shared)
    return ParameterSet(component(name).key, parameters,
                        units=_unit_definitions(p.unit for p in parameters if p.type == "Real"))


def _file_names(stem: str, sets: dict[str, ParameterSet]) -> dict[str, str]:
    """The file of each scenario's parameter set, named by what the values depend on (nothing, scene, variant)."""
    for attributes in ((), ("scene",), ("variant",), ("scene", "variant")):
        groups: dict[tuple, tuple] = {}
        if all(groups.setdefault(tuple(getattr(SCENARIOS[s], a) for a in attributes), ps.parameters) == ps.parameters
               for s, ps in sets.items()):
            return {s: "_".join([stem, *(getattr(SCENARIOS[s], a) for a in attributes)]) + ".ssv" for s in sets}
    raise AssertionError("scene and variant tell every scenario apart")  # pragma: no cover


def _connectors(name: str) -> tuple[Connector, ...]:
    model = component(name).model
    shared = shared_parameters()
    signals = tuple(Connector(f.name, kind, value_kind(f.default), f.metadata.get("unit"))
                    for kind, fields_of in (("input", model.Inputs), ("output", model.Outputs))
                    for f in dataclasses.fields(fields_of))
    parameters = tuple(Connector(f.name, "parameter", value_kind(f.default), f.metadata.get("unit"))
                       for f in dataclasses.fields(model.Parameters) if f.name in shared)
    return signals + parameters


@dataclasses.dataclass(frozen=True)
class _Files:
    """The parameter files of one scenario's bindings."""

    components: dict[str, str]       # component -> file
    shared: str                      # the shared parameters every scenario agrees on
    shared_varying: str              # the shared parameters that differ between scenarios


def _layout() -> dict[str, _Files]:
    per_component = {spec.name: _file_names(spec.key, {s: _component_set(spec.name, sc) for s, sc in SCENARIOS.items()})
                     for spec in COMPONENTS}
    _, varying = _shared_split()
    shared_varying = _file_names("shared", {s: ParameterSet("shared", varying[s]) for s in SCENARIOS})
    return {s: _Files({c: names[s] for c, names in per_component.items()}, "shared.ssv", shared_varying[s])
            for s in SCENARIOS}


def _shared_split() -> tuple[tuple[Parameter, ...], dict[str, tuple[Parameter, ...]]]:
    """The shared parameters equal in every scenario, and by scenario those that are not."""
    per_scenario = {s: shared_values(sc) for s, sc in SCENARIOS.items()}
    names = list(shared_parameters())
    same = [n for n in names if len({per_scenario[s][n].value for s in SCENARIOS}) == 1]
    first = next(iter(per_scenario.values()))
    return (tuple(first[n] for n in same),
            {s: tuple(values[n] for n in names if n not in same) for s, values in per_scenario.items()})


def _structure(name: str, scenario: Scenario, files: _Files | None,
               forced: dict[str, float] | None = None) -> SystemStructure:
    """The SSD of a scenario; ``files`` name the parameter files of its bindings (None: values inline)."""
    forced = forced or {}
    fmu_dir = Path("..") / DEFAULT_OUT.relative_to(ROOT)
    shared = shared_values(scenario)
    components = []
    for spec in COMPONENTS:
        c = spec.name
        parameter_set = _component_set(c, scenario)
        extra = tuple(Parameter(k.split(".", 1)[1], "Real", float(v)) for k, v in forced.items() if k.startswith(c + "."))
        if extra:
            parameter_set = dataclasses.replace(parameter_set, parameters=parameter_set.parameters + extra)
        source = f"parameters/{files.components[c]}" if files else None
        components.append(Component(c, (fmu_dir / f"{c}.fmu").as_posix(), _connectors(c),
                                    (ParameterBinding(parameter_set, source),)))
    if files:
        constant, _ = _shared_split()
        varying = tuple(p for n, p in shared.items() if n not in {q.name for q in constant})
        system_sets = [(constant, files.shared), (varying, files.shared_varying)]
    else:
        system_sets = [(tuple(shared.values()), None)]
    bindings = tuple(ParameterBinding(ParameterSet("shared", ps, units=_unit_definitions(p.unit for p in ps)),
                                      f"parameters/{file}" if file else None) for ps, file in system_sets if ps)
    system_connectors = tuple(Connector(p.name, "parameter", p.type, p.unit) for p in shared.values())
    parameter_connections = tuple(Connection(None, n, owner, n) for n, owners in shared_parameters().items()
                                  for owner in owners)
    signals = tuple(Connection(*k) for k in CONNECTIONS if f"{k[2]}.{k[3]}" not in forced)
    units = _unit_definitions([k.unit for c in components for k in c.connectors if k.type == "Real"]
                              + [k.unit for k in system_connectors if k.type == "Real"])
    root = System(SYSTEM_NAME, tuple(components), system_connectors, signals + parameter_connections, bindings,
                  scenario.description)
    return SystemStructure(name, root, DefaultExperiment(0.0, scenario.stop_time, scenario.step), None, units)


def system_structure(name: str) -> SystemStructure:
    """The SSD of one scenario; FMU sources point from ``ssp_models/`` to ``build/fmus/``."""
    return _structure(name, SCENARIOS[name], _layout()[name])


def structure_for(name: str, scenario: Scenario, forced: dict[str, float] | None = None) -> SystemStructure:
    """An SSP system of the closed loop for any scenario, held in memory with inline
    parameter values; ``forced`` inputs are unconnected and set to constants."""
    structure = _structure(name, scenario, None, forced)
    return dataclasses.replace(structure, path=SSP_MODELS / f"{name}.ssd")


def write_systems(target: Path = SSP_MODELS) -> list[Path]:
    """Write every scenario's SSD and the parameter files they bind; returns the files written."""
    written, contents = [], {}
    for name in SCENARIOS:
        structure = system_structure(name)
        written.append(write_ssd(structure, Path(target) / f"{name}.ssd"))
        for binding in (*structure.system.bindings, *(b for c in structure.components for b in c.bindings)):
            previous = contents.setdefault(binding.source, binding.parameter_set)
            if previous != binding.parameter_set:
                raise ValueError(f"{binding.source}: two scenarios need different values in one file")
    for source, parameter_set in contents.items():
        written.append(write_ssv(parameter_set, Path(target) / source))
    return written


def fmi3_systems(out_dir: Path = SSP_OUT / "fmi3") -> dict[str, Path]:
    """Every system of ``ssp_models/`` on the FMI 3.0 FMUs (built first): ``<out_dir>/<name>.ssd`` and its
    parameter files; returns name -> SSD."""
    import shutil

    build_fmus(fmi=3)
    out = Path(out_dir)
    if (out / "parameters").exists():
        shutil.rmtree(out / "parameters")
    shutil.copytree(SSP_MODELS / "parameters", out / "parameters")
    fmus3 = DEFAULT_OUT3.relative_to(ROOT).as_posix()
    fmus2 = DEFAULT_OUT.relative_to(ROOT).as_posix()
    up = "../" * len(out.resolve().relative_to(ROOT.resolve()).parts)
    systems = {}
    for name in SCENARIOS:
        text = (SSP_MODELS / f"{name}.ssd").read_text(encoding="utf-8")
        systems[name] = out / f"{name}.ssd"
        systems[name].write_text(text.replace(f'source="../{fmus2}/', f'source="{up}{fmus3}/'), encoding="utf-8")
    return systems


def pack_systems(out_dir: Path = SSP_OUT, fmi: int = 2) -> dict[str, Path]:
    """Build the FMUs and pack every system of ``ssp_models/`` as an ``.ssp`` archive, and as a flat one
    (``<name>.flat.ssp``) for tools that read one level only; with ``fmi`` 3, on the FMI 3.0 FMUs, as
    ``<name>.fmi3.ssp``. Returns name -> archive (flat ones as ``<name>.flat``, FMI 3.0 ones as
    ``<name>.fmi3``)."""
    out = Path(out_dir)
    archives = {}
    if fmi == 3:
        for name, ssd in fmi3_systems(out / "fmi3").items():
            archives[f"{name}.fmi3"] = pack_ssp(ssd, out / f"{name}.fmi3.ssp")
        return archives
    build_fmus()
    for name in SCENARIOS:
        archives[name] = pack_ssp(SSP_MODELS / f"{name}.ssd", out / f"{name}.ssp")
        flat = write_flat_ssd(read_system(SSP_MODELS / f"{name}.ssd"), out / "flat" / f"{name}.ssd", strict=True)
        archives[f"{name}.flat"] = pack_ssp(flat, out / f"{name}.flat.ssp")
    return archives


def main(argv=None) -> int:
    for path in write_systems():
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
