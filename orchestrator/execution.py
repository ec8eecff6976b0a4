"""An execution: an SSP system of FMUs run at a fixed macro step T0.

:class:`Execution` flattens the system (:mod:`orchestrator.structure`: qualified component
names, routes through every level, start values from the bindings of every level and
from the run's own values), loads each FMU file once
(:class:`~orchestrator.instance.FmuModel`), instantiates every component, initializes with
the connections propagated (and algebraic loops solved), then steps
t_k = t_0 + k T0 with the chosen algorithm, telling its observers after every
communication point. Instances are terminated and freed, and observers finished, also
when the run fails. An FMU that discards a step and asks to terminate ends the run
normally at that point (:attr:`Execution.terminated` says who and when).

Everything wrong with the system is found before the first step, and reported as one
:class:`~orchestrator.OrchestratorError` naming the file and element.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import OrchestratorError
from .algorithm import ALGORITHMS, Link, LoopSettings, Wiring, time_grid
from .experiment import Times, fmu_times, resolve_experiment
from .instance import FmuInstance, FmuModel, SlaveError, SlaveTerminated, finite_problem
from .observer import Observer
from .ssp import SystemStructure
from .structure import FlatSystem, flatten, fmu_type

__all__ = ["RunConfig", "Execution", "simulate", "recordable"]


@dataclass(frozen=True)
class RunConfig:
    """How to run a system; ``None`` takes the SSD's (then the FMUs') default.

    ``values`` (name -> value, names relative to the root system: ``Component.variable``,
    ``Sub.Component.variable`` or a system connector) are applied over every binding.
    """

    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "jacobi"
    values: dict[str, object] = field(default_factory=dict)
    start_time: float | None = None
    loop_tolerance: float = LoopSettings.tolerance
    loop_iterations: int = LoopSettings.max_iterations
    strict: bool = False     # a name in a parameter binding that matches nothing is an error, not a warning


class Execution:
    """A prepared run of one system; see the module docstring.

    Parameters
    ----------
    system : SystemStructure
    config : RunConfig
    times_required : bool
        False: prepare also when start, stop or step cannot be resolved (``info``); the
        problems are in ``experiment.problems`` and a run raises the first.
    """

    def __init__(self, system: SystemStructure, config: RunConfig = RunConfig(), times_required: bool = True):
        if config.algorithm not in ALGORITHMS:
            raise OrchestratorError(f"unknown algorithm '{config.algorithm}' (choose {', '.join(ALGORITHMS)})")
        if not (isinstance(config.loop_iterations, int) and config.loop_iterations >= 2):
            raise OrchestratorError(f"loop_iterations = {config.loop_iterations!r}: at least 2 (a loop has converged "
                                    f"when two iterations agree)")
        if not 0.0 <= config.loop_tolerance < math.inf:
            raise OrchestratorError(f"loop_tolerance = {config.loop_tolerance!r}: must be finite and not negative")
        self.system = system
        self.config = config
        self.algorithm = ALGORITHMS[config.algorithm]()
        self._where = system.where()
        self.models: dict[Path, FmuModel] = {}
        self.instances: list[FmuInstance] = []
        self._all_instances: list[FmuInstance] = []   # also the freed ones: their messages stay readable
        self.terminated: SlaveTerminated | None = None
        try:
            self._prepare(times_required)
        except Exception:
            self.close()
            raise

    def _load(self, path: Path) -> FmuModel:
        if path not in self.models:
            self.models[path] = FmuModel(path, self.system.display(path))
        return self.models[path]

    def _prepare(self, times_required: bool) -> None:
        self.flat: FlatSystem = flatten(self.system, self._load, self.config.strict)
        self.component_models = {name: c.model for name, c in self.flat.components.items()}
        self.experiment = self._experiment(times_required)
        self.start_time, self.stop_time, self.step = self.experiment.start, self.experiment.stop, self.experiment.step
        if not self.experiment.problems:
            self.n_steps, self.times = time_grid(self.start_time, self.stop_time, self.step)
        self.start_values = self.flat.start_values(self.config.values)
        self._recorded: list[str] = []
        self._wiring = None
        self._check_unconnected_inputs()

    # -- preparation -----------------------------------------------------------------
    def _experiment(self, require: bool):
        d = self.system.default_experiment
        asked = Times(self.config.start_time, self.config.stop_time, self.config.step)
        experiment = resolve_experiment(asked, Times(d.start_time, d.stop_time, d.step_size),
                                        {name: fmu_times(m.description) for name, m in self.component_models.items()},
                                        self._where)
        return experiment.require() if require else experiment

    def variable(self, qualified: str, where: str):
        """(component, fmpy variable) of ``Component.variable``."""
        return self.flat.variable(qualified, where)

    def _check_unconnected_inputs(self) -> None:
        for qualified in self.flat.unconnected_inputs():
            component, v = self.variable(qualified, "input")
            if v.start is None and v.name not in self.start_values[component]:
                raise OrchestratorError(f"{self._where}: input '{qualified}' is not connected and has no start value")

    @property
    def cycles(self) -> list[list[str]]:
        """The algebraic loops of the system: components whose outputs depend on each other at once."""
        wiring = self._wiring_of_routes()
        return [[self._names[i] for i in group] for group in wiring.cycles]

    def _wiring_of_routes(self):
        """A wiring of placeholders, for what the structure implies before anything is instantiated."""
        self._names = list(self.flat.components)
        index = {n: i for i, n in enumerate(self._names)}

        class Placeholder:
            def __init__(self, name):
                self.name, self.input_names, self.output_names = name, [], []

        slaves = [Placeholder(n) for n in self._names]
        links, inputs = [], []
        for r in self.flat.routes:
            links.append(Link(index[r.src], 0, index[r.dst], len(inputs), text=r.type == "String"))
            inputs.append((r.dst, r.dst_variable))
        model = self.component_models
        return Wiring(slaves, links, lambda dst, slot: model[inputs[slot][0]].depends_on(inputs[slot][1]))

    # -- what observers read ---------------------------------------------------------
    def output_variables(self) -> list[str]:
        """Every output of every component that can be recorded (not Binary, not an array, not a clock),
        and the root system's output connectors."""
        names = [f"{name}.{v.name}" for name, c in self.flat.components.items()
                 for v in c.model.description.modelVariables if v.causality == "output" and recordable(v)]
        return names + list(self.flat.outputs)

    def unrecorded_outputs(self) -> list[str]:
        """The outputs :meth:`output_variables` leaves out, with their type."""
        return [f"{name}.{v.name} ({'an array' if getattr(v, 'dimensions', None) else v.type})"
                for name, c in self.flat.components.items()
                for v in c.model.description.modelVariables if v.causality == "output" and not recordable(v)]

    def variable_type(self, qualified: str) -> str:
        """The SSP type (Real, Integer, Boolean, String, Enumeration) of a variable, whatever its FMI version's name."""
        if qualified in self.flat.outputs:
            component, variable, _ = self.flat.outputs[qualified]
            qualified = f"{component}.{variable}"
        return fmu_type(self.variable(qualified, "recorded variable")[1])

    def value_source(self, qualified: str):
        """Where the current value of a variable (or of a root output connector) is kept:
        ``(position, None, map)`` for a number, at ``values[position]``, to be passed through
        ``map`` (an Affine) unless it is None; ``(None, (list, slot), None)`` for a String."""
        scale = None
        if qualified in self.flat.outputs:
            component, variable, scale = self.flat.outputs[qualified]
            qualified = f"{component}.{variable}"
        component, v = self.variable(qualified, "recorded variable")
        instance = self._instance[component]
        scale = None if scale is None or scale.is_identity else scale
        for names, offset in ((instance.output_names, self._offsets[component][0]),
                              (instance.input_names, self._offsets[component][1])):
            if v.name in names:
                return offset + names.index(v.name), None, scale
        for names, texts in ((instance.text_output_names, instance.out_texts),
                             (instance.text_input_names, instance.in_texts)):
            if v.name in names:
                return None, (texts, names.index(v.name)), None
        raise OrchestratorError(f"recorded variable '{qualified}' is not exchanged")  # pragma: no cover

    def _share_values(self) -> None:
        """Every number exchanged, in one array: the outputs of all instances, then their inputs.
        Each instance keeps views of it, so that an observer reads a communication point with one
        indexing operation and one sum finds a NaN or infinity anywhere."""
        n_out = sum(len(i.output_names) for i in self.instances)
        self.values = np.zeros(n_out + sum(len(i.input_names) for i in self.instances))
        self._outputs = self.values[:n_out]
        self._offsets = {}
        out_at, in_at = 0, n_out
        for instance in self.instances:
            n_o, n_i = len(instance.output_names), len(instance.input_names)
            instance.attach_values(self.values[in_at:in_at + n_i], self.values[out_at:out_at + n_o])
            self._offsets[instance.name] = (out_at, in_at)
            out_at, in_at = out_at + n_o, in_at + n_i

    # -- the run ---------------------------------------------------------------------
    def _instantiate(self) -> None:
        self._instance = {}
        self._all_instances = []
        for name in self.flat.components:
            instance = self.component_models[name].instantiate(name)
            self.instances.append(instance)
            self._all_instances.append(instance)
            self._instance[name] = instance

    def _wire(self, recorded: list[str]) -> Wiring:
        """Tell the instances what they exchange every step (connected inputs, outputs connected or
        ``recorded``) and link them: also again, on kept instances, when another run records otherwise."""
        names = list(self.flat.components)
        index = {n: i for i, n in enumerate(names)}
        read: dict[str, list[str]] = {n: [] for n in names}
        inputs: dict[str, list[str]] = {n: [] for n in names}
        for r in self.flat.routes:
            if r.src_variable not in read[r.src]:
                read[r.src].append(r.src_variable)
            inputs[r.dst].append(r.dst_variable)
        for qualified in recorded:
            if qualified in self.flat.outputs:
                component, name, _ = self.flat.outputs[qualified]
            else:
                component, v = self.variable(qualified, "recorded variable")
                name = v.name
            if name not in read[component] and name not in inputs[component]:
                read[component].append(name)
        for name in names:
            self._instance[name].prepare(inputs[name], read[name])
        self._share_values()
        links = []
        for r in self.flat.routes:
            src, dst = self._instance[r.src], self._instance[r.dst]
            text = r.type == "String"
            src_slot = (src.text_output_names if text else src.output_names).index(r.src_variable)
            dst_slot = (dst.text_input_names if text else dst.input_names).index(r.dst_variable)
            links.append(Link(index[r.src], src_slot, index[r.dst], dst_slot, r.affine.factor, r.affine.offset, text,
                              r.mapping))
        loops = LoopSettings(self.config.loop_tolerance, self.config.loop_iterations)
        return Wiring(self.instances, links,
                      lambda dst, slot: self.instances[dst].model.depends_on(self.instances[dst].input_names[slot]),
                      loops)

    def run(self, observers: list[Observer] = (), values: dict[str, object] | None = None, keep: bool = False) -> int:
        """Run the system; returns the number of steps made.

        Parameters
        ----------
        observers : list of Observer
        values : dict, optional
            Values for this run, over the SSD's bindings and the config's values.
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
            self.start_values = self.flat.start_values({**self.config.values, **values})
        self.terminated = None
        self._stop_requested = False
        k = 0
        error = None
        started = []
        for o in observers:   # what an observer cannot do is found before anything is instantiated
            try:
                o.prepare(self)
            except BaseException as e:
                for p in started:
                    p.finished(0, e)
                raise
            started.append(o)
        errors = np.seterr(all="ignore")  # non-finite values are reported by name below, not as warnings
        try:
            try:  # a failure before the first step is a problem of the input, not of the run
                if self.instances:   # kept from the last run
                    for instance in self.instances:
                        instance.reset()
                else:
                    self._instantiate()
                    self._wiring = None
                if self._wiring is None or self._recorded != recorded:
                    self._wiring = self._wire(recorded)
                    self._recorded = recorded
                wiring = self._wiring
                for instance in self.instances:
                    instance.setup(self.start_time, self.stop_time)
                    instance.set_start_values(self.start_values[instance.name])
                for instance in self.instances:
                    instance.enter_initialization()
                self.algorithm.initialize(wiring, self.times[0])
                for instance in self.instances:
                    instance.exit_initialization()
                wiring.exchange(self.times[0])
                self._check_finite(self.times[0])
            except SlaveError as e:
                raise OrchestratorError(f"{self._where}: initialization failed: {e}") from None
            for o in observers:
                o.started(self, self.times)
                o.observed(0, self.times[0])
            for k in range(1, self.n_steps + 1):
                t = self.times[k - 1]
                try:
                    self.algorithm.step(wiring, t, self.times[k] - t)
                except SlaveTerminated as stop:
                    self.terminated = stop
                    k -= 1
                    break
                self._check_finite(self.times[k])
                for o in observers:
                    o.observed(k, self.times[k])
                if self._stop_requested:
                    break
            else:
                k = self.n_steps
        except BaseException as e:  # also an interruption: observers must know the run did not end normally
            error = e
            raise
        finally:
            np.seterr(**errors)
            for o in started:
                o.finished(k, error)
            if error is not None or not keep or self.terminated is not None:
                self._free_instances()
        return k

    def stop(self) -> None:
        """End the run normally after this communication point (an observer may call it: a person who
        has driven enough, a window closed)."""
        self._stop_requested = True

    def set_inputs(self, values: dict[str, object]) -> None:
        """Set inputs that no connection feeds (``Component.variable`` -> value) on the running instances,
        for the steps that follow: what a person or a device puts in between two steps (an observer's
        :meth:`~orchestrator.observer.Observer.observed` may call it; libcosim calls this a manipulator).
        For values set at every step, :meth:`inputs_setter` prepares the calls once."""
        self.inputs_setter(list(values))(list(values.values()))

    def inputs_setter(self, names: list[str]):
        """A function that sets the inputs ``names`` (that no connection feeds) to the values it is given, in
        that order: the names checked and resolved once, one FMI call per instance and type when called.

        Raises
        ------
        OrchestratorError
            For a name that is not such an input, or when no run is under way.
        """
        free = set(self.flat.unconnected_inputs())
        by_component: dict[str, tuple[list[int], list[str]]] = {}
        for j, qualified in enumerate(names):
            if qualified not in free:
                raise OrchestratorError(f"{self._where}: '{qualified}' is not an input that no connection feeds")
            component, v = self.variable(qualified, "input")
            positions, variables = by_component.setdefault(component, ([], []))
            positions.append(j)
            variables.append(v.name)
        instances = {instance.name: instance for instance in self.instances}
        setters = []
        for component, (positions, variables) in by_component.items():
            if component not in instances:
                raise OrchestratorError(f"{self._where}: no run is under way to set inputs of '{component}' in")
            setters.append((instances[component].value_setter(variables), positions))

        def set_values(values) -> None:
            for setter, positions in setters:
                setter([values[j] for j in positions])
        return set_values

    @property
    def loop_statistics(self) -> tuple[int, int, int]:
        """(times a loop was solved, iterations in all, most iterations of one solve) of the last run."""
        w = self._wiring
        return (w.loop_solves, w.loop_iterations, w.loop_max_iterations) if w is not None else (0, 0, 0)

    def _free_instances(self) -> None:
        for instance in self.instances:
            instance.free()
        self.instances = []

    def _check_finite(self, t: float) -> None:
        if math.isfinite(self._outputs.sum()):
            return
        for instance in self.instances:   # which one (if none: finite values whose sum overflowed)
            problem = finite_problem(instance, t)
            if problem:
                raise SlaveError(problem)

    def warnings(self) -> list[tuple[str, str]]:
        """(who, text) of every warning: what the system's files hold that was ignored and the outputs that
        cannot be recorded (who: the engine, as ""), then what the FMUs logged (who: the instance), in order."""
        unrecorded = self.unrecorded_outputs()
        notes = self.flat.notes + ([f"not recorded (values the engine does not exchange): {', '.join(unrecorded)}"]
                                   if unrecorded and self._recorded else [])
        return [("", note) for note in notes] + \
            [w for instance in self._all_instances for w in instance.log.of_status("warning")]

    def close(self) -> None:
        self._free_instances()
        for model in self.models.values():
            model.close()


def recordable(variable) -> bool:
    """Whether a variable's values can be recorded (and exchanged): not a Binary, a clock or an array."""
    return variable.type not in ("Binary", "Clock") and not getattr(variable, "dimensions", None)


def simulate(system: SystemStructure, config: RunConfig = RunConfig(), observers: list[Observer] = ()) -> int:
    """Prepare and run ``system`` once; the FMUs' unpacked folders are removed afterwards."""
    execution = Execution(system, config)
    try:
        return execution.run(observers)
    finally:
        execution.close()
