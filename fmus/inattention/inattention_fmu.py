"""Inattention FMU: inattention index eq. 5 and the distraction warning (README.md beside this file)."""
from truckfmu import CoreModelSlave

from truckassist.inattention import InattentionMonitor


class Inattention(CoreModelSlave):
    model_class = InattentionMonitor
    description = "Inattention index from head yaw and visible road area (eq. 5), and the distraction warning"
