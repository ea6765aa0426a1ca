"""dlcc_pin: dynamic load carrying capacity of manipulators under closed-loop SDRE control."""

from .errors import DlccError
from .motors import Motors
from .robot import Payload, Robot, load_robot

__all__ = ["DlccError", "Motors", "Payload", "Robot", "load_robot"]
__version__ = "0.1.0"
