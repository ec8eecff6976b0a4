"""SteeringFeedback FMU: steering-wheel torque eq. 11 for a force-feedback wheel (README.md beside this file)."""
from truckfmu import CoreModelSlave

from truckassist.feedback import SteeringFeedback as SteeringFeedbackModel


class SteeringFeedback(CoreModelSlave):
    model_class = SteeringFeedbackModel
    description = "Steering-wheel force feedback (eq. 11) scaled for a device, guidance torque and haptic warning"
