"""The compiled model in Python: ``Mechanism`` (``mechanism``) over the compiled C (``library``), its
simulations (``simulation``), statics (``statics``) and the export to Pinocchio (``export``)."""

from .mechanism import Mechanism, SimulationResult, load

__all__ = ["Mechanism", "SimulationResult", "load"]
