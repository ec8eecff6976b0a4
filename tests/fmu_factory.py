"""FMUs of other people's kind, built in the tests: plain pythonfmu builds, without this project's glue or shim."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

__all__ = ["build_plain_fmu", "chain_system", "CLOCK_SLAVE", "DOUBLER_SLAVE", "PLAIN_SLAVE", "NONE_LATER_SLAVE",
           "UNDECIDED_LATER_SLAVE"]


def build_plain_fmu(folder: Path, script: str, source: str) -> Path:
    """Build ``source`` (a pythonfmu slave script saved as ``script``) with pythonfmu's defaults into ``folder``."""
    (folder / script).write_text(source)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", script, "-d", "."], check=True,
                   capture_output=True, cwd=folder)
    return folder


# y = t + dt after each step: a clock
CLOCK_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Clock(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, t, dt):
        self.y = t + dt
        return True
'''

DOUBLER_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Doubler(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, t, dt):
        self.y = 2.0 * self.u
        return True
'''

CHAIN_SSD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="foreign">
  <ssd:System name="Chain">
    <ssd:Elements>
      <ssd:Component name="clock" source="Clock.fmu">
        <ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="gain" source="Doubler.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="clock" startConnector="y" endElement="gain" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
'''

# x = 1 + t: one Real output without a unit, pythonfmu's defaults everywhere
PLAIN_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PlainSlave(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x = 1.0
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def do_step(self, t, dt):
        self.x += dt
        return True
'''


def chain_system(folder: Path) -> Path:
    """Clock -> Doubler as plain pythonfmu FMUs and an SSD ``chain.ssd`` (name "foreign") coupling them."""
    for script, source in (("clock.py", CLOCK_SLAVE), ("doubler.py", DOUBLER_SLAVE)):
        build_plain_fmu(folder, script, source)
    (folder / "chain.ssd").write_text(CHAIN_SSD)
    return folder / "chain.ssd"


# its get_real, its own rather than pythonfmu's (which converts), hands over None for y from its fifth step on
NONE_LATER_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NoneLater(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.steps = 0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def get_real(self, vrs):
        return [None if self.steps >= 5 else self.y for _ in vrs]

    def do_step(self, t, dt):
        self.steps += 1
        self.y = t + dt
        return True
'''


# its do_step answers from its fifth step (from t = 0.4 s) with something neither true nor false
UNDECIDED_LATER_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Undecided:
    def __bool__(self):
        raise ValueError("neither true nor false")


class UndecidedLater(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.steps = 0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, t, dt):
        self.steps += 1
        self.y = 10.0 * (t + dt)
        return Undecided() if self.steps >= 5 else True
'''
