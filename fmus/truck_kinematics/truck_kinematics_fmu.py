"""TruckKinematics FMU: the truck of eq. 1-2 (README.md beside this file)."""
from truckfmu import CoreModelSlave

from truckassist.vehicle import Truck


class TruckKinematics(CoreModelSlave):
    model_class = Truck
    description = "Kinematics of the car-like truck (paper eq. 1-2) with lock angle, speed range and speed lag"
