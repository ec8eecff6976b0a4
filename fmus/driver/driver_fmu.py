"""Driver FMU: a synthetic distracted driver, or replay of a recorded trace (README.md beside this file)."""
from truckfmu import CoreModelSlave

from truckassist.driver import Driver as DriverModel


class Driver(CoreModelSlave):
    model_class = DriverModel
    description = "Synthetic distracted driver (glances, two-point steering) or replay of a recorded trace"
