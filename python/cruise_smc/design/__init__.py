"""Design tasks on top of the exact engine: identify a plant from an encoder log
(:mod:`cruise_smc.design.identify`, logs in :mod:`cruise_smc.design.log`)."""

from .identify import MODELS, Identification, identify, propagate
from .log import EncoderLog, read_log

__all__ = [
    "MODELS",
    "EncoderLog",
    "Identification",
    "identify",
    "propagate",
    "read_log",
]
