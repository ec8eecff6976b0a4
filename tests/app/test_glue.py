"""The FMU glue (fmus/truckfmu.py) around a core model of its own, called in Python as pythonfmu's C++ calls it.

pythonfmu's C++ reads the values a getter returns with PyFloat_AsDouble, PyLong_AsLong and PyObject_IsTrue,
which take a value of a numpy type as it is and, on a wrong one, pass -1 on with the Python exception left
set: the glue hands each value over as its FMI type's Python type, and refuses one that is none (pythonfmu
makes the exception fmi2Fatal and logs it).
"""
import numpy as np
import pytest

from truckapp.build import ROOT
from truckassist.model import Model, quantity, record


@record
class ToyParameters:
    gain: float = quantity(2.0, "1", "gain")


@record
class ToyInputs:
    u: float = quantity(0.0, "1", "input")


@record
class ToyOutputs:
    y: float = quantity(0.0, "1", "gain * u")
    z: float = quantity(0.0, "1", "what the core answered")
    n: int = quantity(0, None, "what the core answered, as a count")
    on: bool = quantity(False, None, "what the core answered, as a flag")


@record
class ToyState:
    k: int = 0


class Toy(Model):
    """A core model whose outputs z, n and on are what the test sets ``answer`` to."""

    Parameters, Inputs, Outputs, State = ToyParameters, ToyInputs, ToyOutputs, ToyState
    feedthrough = {"y": ("u",)}
    answer = None

    def initial_state(self):
        return ToyState()

    def outputs(self, state, inputs):
        a = self.answer
        return ToyOutputs(y=np.float64(self.params.gain * inputs.u), z=a, n=a, on=a)

    def step(self, state, inputs, t, dt):
        return ToyState(state.k + 1)


@pytest.fixture
def slave(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "fmus"))
    import truckfmu

    toy = type("ToySlave", (truckfmu.CoreModelSlave,), {"model_class": Toy})(instance_name="toy", resources=None)
    toy.exit_initialization_mode()
    toy.vr = {v.name: vr for vr, v in toy.vars.items()}
    return toy


GETTERS = {"Real": "get_real", "Integer": "get_integer", "Boolean": "get_boolean"}


@pytest.mark.parametrize("answer, fmi_type, names, expected", [
    (np.float64(0.5), "Real", ["z"], [0.5]),
    (np.float32(0.5), "Real", ["y", "z"], [0.0, 0.5]),      # outputs alone
    (np.float32(0.5), "Real", ["gain", "z", "u"], [2.0, 0.5, 0.0]),  # outputs, a parameter and an input
    (np.int64(3), "Integer", ["n"], [3]),
    (np.bool_(True), "Boolean", ["on"], [True]),
])
def test_a_value_of_a_numpy_type_is_handed_over_as_its_fmi_types_python_type(slave, monkeypatch, answer, fmi_type,
                                                                            names, expected):
    monkeypatch.setattr(Toy, "answer", answer)
    got = getattr(slave, GETTERS[fmi_type])([slave.vr[n] for n in names])
    assert got == expected
    assert [type(v) for v in got] == [type(v) for v in expected]


@pytest.mark.parametrize("fmi_type, names", [("Real", ["z"]), ("Real", ["y", "z"]), ("Real", ["u", "z"]),
                                             ("Integer", ["n"])])
def test_a_core_answer_that_is_no_number_is_refused_not_handed_over(slave, monkeypatch, fmi_type, names):
    monkeypatch.setattr(Toy, "answer", None)
    with pytest.raises(TypeError, match="NoneType"):
        getattr(slave, GETTERS[fmi_type])([slave.vr[n] for n in names])


def test_inputs_set_together_are_all_taken_and_the_outputs_follow(slave):
    slave.set_real([slave.vr["u"]], [0.25])
    assert slave.get_real([slave.vr["y"]]) == [0.5]
    slave.set_real([slave.vr["u"], slave.vr["gain"]], [0.5, 2.0])   # the parameter given its value again
    assert slave.get_real([slave.vr["y"], slave.vr["u"]]) == [1.0, 0.5]
    with pytest.raises(ValueError, match="parameter 'gain' is fixed"):
        slave.set_real([slave.vr["u"], slave.vr["gain"]], [0.5, 3.0])
