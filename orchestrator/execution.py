"""An execution: an SSP system of FMUs run at a fixed macro step T0.

:class:`Execution` loads each FMU file once (:class:`~orchestrator.instance.FmuModel`),
instantiates every component, applies the parameter bindings of the SSD (component
bindings in order, then system bindings, then the run's own ``set`` values),
initializes with the connections propagated, then steps t_k = t_0 + k T0 with the
chosen algorithm, telling its observers after every communication point. Instances
are terminated and freed, and observers finished, also when the run fails.

Everything wrong with the system is found before the first step, and reported
as one :class:`~orchestrator.OrchestratorError` naming the file and element.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import OrchestratorError
from .algorithm import ALGORITHMS, Link, Wiring, time_grid
from .experiment import Times, fmu_times, resolve_experiment
from .instance import FmuInstance, FmuModel, SlaveError, finite_problem
from .observer import Observer
from .ssp import SystemStructure
from .values import convert_value, settable_problem

__all__ = ["RunConfig", "Execution", "simulate"]


@dataclass(frozen=True)
class RunConfig:
    """How to run a system; ``None`` takes the SSD's (then the FMUs') default."""

    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "jacobi"
    values: dict[str, str] = field(default_factory=dict)   # "Component.variable" -> value, applied last
    start_time: float | None = None


class Execution:
    """A prepared run of one system; see the module docstring.

    Parameters
    ----------
    system : SystemStructure
    config : RunConfig
    """

    def __init__(self, system: SystemStructure, config: RunConfig = RunConfig(), times_required: bool = True):
        if config.algorithm not in ALGORITHMS:
            raise OrchestratorError(f"unknown algorithm '{config.algorithm}' (choose {', '.join(ALGORITHMS)})")
        self.system = system
        self.config = config
        self.algorithm = ALGORITHMS[config.algorithm]()
        where = str(system.path) if system.path else system.name
        self._where = where
        self.models: dict[Path, FmuModel] = {}
        self.component_models: dict[str, FmuModel] = {}
        self.instances: list[FmuInstance] = []
        self._all_instances: list[FmuInstance] = []   # also the freed ones: their messages stay readable
        try:
            self._prepare(config, times_required)
        except Exception:
            self.close()
            raise

    def _prepare(self, config: RunConfig, times_required: bool) -> None:
        where = self._where
        system = self.system
        for c in system.components:
            path = system.resolve(c.source)
            if path not in self.models:
                if not path.is_file():
                    raise OrchestratorError(f"{where}: component '{c.name}': FMU '{c.source}' not found ({path})")
                self.models[path] = FmuModel(path)
            self.component_models[c.name] = self.models[path]
        self.experiment = self._experiment(times_required)
        self.start_time, self.stop_time, self.step = self.experiment.start, self.experiment.stop, self.experiment.step
        if not self.experiment.problems:
            self.n_steps, self.times = time_grid(self.start_time, self.stop_time, self.step)
        self.start_values = self._start_values()
        self.links_by_name = self._links()
        self._recorded: list[str] = []
        self._wiring = None
        self._check_unconnected_inputs()

    # -- preparation -----------------------------------------------------------------
    def _experiment(self, require: bool = True):
        d = self.system.default_experiment
        asked = Times(self.config.start_time, self.config.stop_time, self.config.step)
        experiment = resolve_experiment(asked, Times(d.start_time, d.stop_time, d.step_size),
                                        {name: fmu_times(m.description) for name, m in self.component_models.items()},
                                        self._where)
        return experiment.require() if require else experiment

    def variable(self, qualified: str, where: str):
        """(component, variable description) of ``Component.variable``."""
        component, _, name = qualified.partition(".")
        if component not in self.component_models:
            raise OrchestratorError(f"{where}: no component '{component}' in {self._where}")
        v = self.component_models[component].variables.get(name)
        if v is None:
            raise OrchestratorError(f"{where}: component '{component}' ({self.component_models[component].path.name}) "
                                    f"has no variable '{name}'")
        return component, v

    def _start_values(self, run_values: dict[str, str] | None = None) -> dict[str, dict[str, object]]:
        values: dict[str, dict[str, object]] = {c.name: {} for c in self.system.components}

        def put(qualified, value, where):
            component, v = self.variable(qualified, where)
            problem = settable_problem(v)
            if problem:
                raise OrchestratorError(f"{where}: '{qualified}' {problem}")
            values[component][v.name] = convert_value(v.type, value, f"{where}: '{qualified}'")

        for c in self.system.components:
            for b in c.bindings:
                for p in b.parameter_set.parameters:
                    where = f"{b.parameter_set.source or self._where}: parameter '{p.name}'"
                    put(f"{c.name}.{b.prefix}{p.name}", p.value, where)
        for b in self.system.bindings:
            for p in b.parameter_set.parameters:
                put(f"{b.prefix}{p.name}", p.value, f"{b.parameter_set.source or self._where}: parameter '{p.name}'")
        for qualified, text in (self.config.values if run_values is None else run_values).items():
            put(qualified, text, f"value {qualified} = {text}")
        return values

    def _links(self) -> dict[tuple[str, str], list[tuple[str, str, float, float]]]:
        """(dst component, input) -> [(src component, output, factor, offset)] from the SSD."""
        links: dict[tuple[str, str], list] = {}
        for k in self.system.connections:
            where = f"{self._where}: connection {k.start} -> {k.end}"
            _, out = self.variable(k.start, where)
            _, inp = self.variable(k.end, where)
            if out.causality != "output":
                raise OrchestratorError(f"{where}: '{k.start}' is an {out.causality}, not an output")
            if inp.causality != "input":
                raise OrchestratorError(f"{where}: '{k.end}' is an {inp.causality}, not an input")
            if out.type != inp.type:
                raise OrchestratorError(f"{where}: connects a {out.type} to a {inp.type}")
            if out.type == "String":
                raise OrchestratorError(f"{where}: String connections are not supported")
            if k.transformation is not None and out.type != "Real":
                raise OrchestratorError(f"{where}: a LinearTransformation needs Real connectors")
            if out.unit and inp.unit and out.unit != inp.unit:
                raise OrchestratorError(f"{where}: units differ ({out.unit} -> {inp.unit}); unit conversion is not supported")
            if (k.end_element, k.end_connector) in links:
                raise OrchestratorError(f"{where}: input '{k.end}' is connected twice")
            t = k.transformation
            links[(k.end_element, k.end_connector)] = (k.start_element, k.start_connector,
                                                       t.factor if t else 1.0, t.offset if t else 0.0)
        return links

    def _check_unconnected_inputs(self) -> None:
        for component, model in self.component_models.items():
            for v in model.description.modelVariables:
                if v.causality == "input" and (component, v.name) not in self.links_by_name \
                        and v.start is None and v.name not in self.start_values[component]:
                    raise OrchestratorError(f"{self._where}: input '{component}.{v.name}' is not connected "
                                            f"and has no start value")

    # -- what observers read ---------------------------------------------------------
    def output_variables(self) -> list[str]:
        return [f"{c.name}.{v.name}" for c in self.system.components
                for v in self.component_models[c.name].description.modelVariables if v.causality == "output"]

    def variable_type(self, qualified: str) -> str:
        return self.variable(qualified, "recorded variable")[1].type

    def value_source(self, qualified: str) -> tuple[np.ndarray, int]:
        """The array and slot where the current value of a variable is kept."""
        component, v = self.variable(qualified, "recorded variable")
        instance = self._instance[component]
        if v.name in instance.output_names:
            return instance.out_values, instance.output_names.index(v.name)
        return instance.in_values, instance.input_names.index(v.name)

    # -- the run ---------------------------------------------------------------------
    def _instantiate(self, recorded: list[str]) -> Wiring:
        names = [c.name for c in self.system.components]
        index = {n: i for i, n in enumerate(names)}
        read: dict[str, list[str]] = {n: [] for n in names}
        inputs: dict[str, list[str]] = {n: [] for n in names}
        for (dst, inp), (src, out, _, _) in self.links_by_name.items():
            if out not in read[src]:
                read[src].append(out)
            inputs[dst].append(inp)
        for qualified in recorded:
            component, v = self.variable(qualified, "recorded variable")
            if v.name not in read[component] and v.name not in inputs[component]:
                read[component].append(v.name)
        self._instance = {}
        self._all_instances = []
        for name in names:
            instance = FmuInstance(name, self.component_models[name])
            self.instances.append(instance)
            self._all_instances.append(instance)
            self._instance[name] = instance
            model = self.component_models[name]
            instance.prepare(inputs[name], read[name], any(model.depends_on(i) for i in inputs[name]))
        links = []
        for (dst, inp), (src, out, factor, offset) in self.links_by_name.items():
            links.append(Link(index[src], self._instance[src].output_names.index(out),
                              index[dst], self._instance[dst].input_names.index(inp), factor, offset))
        return Wiring(self.instances, links,
                      lambda dst, slot: self.instances[dst].model.depends_on(self.instances[dst].input_names[slot]))

    def run(self, observers: list[Observer] = (), values: dict[str, str] | None = None, keep: bool = False) -> int:
        """Run the system; returns the number of steps made.

        Parameters
        ----------
        observers : list of Observer
        values : dict, optional
            ``Component.variable`` -> value for this run, over the SSD's bindings and the
            config's values.
        keep : bool
            Keep the instances after a successful run: the next run resets them with
            fmi2Reset instead of instantiating again (a sweep's worker does this).

        Raises
        ------
        OrchestratorError
            With the instance, the variable or call, and the time, when an FMU fails
            or an output becomes NaN or infinite. Observers have been finished first.
        """
        self.experiment.require()
        recorded = [v for o in observers for v in o.wants(self)]
        if values is not None:
            self.start_values = self._start_values({**self.config.values, **values})
        k = 0
        error = None
        started = []
        errors = np.seterr(all="ignore")  # non-finite values are reported by name below, not as warnings
        try:
            try:  # a failure before the first step is a problem of the input, not of the run
                if self.instances and self._recorded == recorded:
                    for instance in self.instances:
                        instance.reset()
                    wiring = self._wiring
                else:
                    self._free_instances()
                    wiring = self._wiring = self._instantiate(recorded)
                    self._recorded = recorded
                for instance in self.instances:
                    instance.setup(self.start_time, self.stop_time)
                    instance.set_start_values(self.start_values[instance.name])
                for instance in self.instances:
                    instance.enter_initialization()
                self.algorithm.initialize(wiring)
                for instance in self.instances:
                    instance.exit_initialization()
                wiring.exchange()
                self._check_finite(self.times[0])
            except SlaveError as e:
                raise OrchestratorError(f"{self._where}: initialization failed: {e}") from None
            for o in observers:
                o.started(self, self.times)
                started.append(o)
                o.observed(0, self.times[0])
            for k in range(1, self.n_steps + 1):
                t = self.times[k - 1]
                self.algorithm.step(wiring, t, self.times[k] - t)
                self._check_finite(self.times[k])
                for o in observers:
                    o.observed(k, self.times[k])
            k = self.n_steps
        except OrchestratorError as e:
            error = e
            raise
        finally:
            np.seterr(**errors)
            for o in started:
                o.finished(k, error)
            if error is not None or not keep:
                self._free_instances()
        return k

    def _free_instances(self) -> None:
        for instance in self.instances:
            instance.free()
        self.instances = []

    def _check_finite(self, t: float) -> None:
        for instance in self.instances:
            problem = finite_problem(instance, t)
            if problem:
                raise SlaveError(problem)

    def warnings(self) -> list[tuple[str, str]]:
        """(instance, text) of every warning the FMUs logged, in order."""
        return [w for instance in self._all_instances for w in instance.log.of_status("warning")]

    def close(self) -> None:
        self._free_instances()
        for model in self.models.values():
            model.close()


def simulate(system: SystemStructure, config: RunConfig = RunConfig(), observers: list[Observer] = ()) -> int:
    """Prepare and run ``system`` once; the FMUs' unpacked folders are removed afterwards."""
    execution = Execution(system, config)
    try:
        return execution.run(observers)
    finally:
        execution.close()
