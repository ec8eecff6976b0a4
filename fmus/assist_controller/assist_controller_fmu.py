"""AssistController FMU: desired speed eq. 3 and shared control eq. 8-10 (README.md beside this file)."""
from truckfmu import CoreModelSlave

from truckassist.controller import AssistController as AssistControllerModel


class AssistController(CoreModelSlave):
    model_class = AssistControllerModel
    description = "Inattention-aware assistant: desired speed (eq. 3) and shared control law (eq. 8-10)"
