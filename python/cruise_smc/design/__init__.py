"""Design tasks on top of the exact engine: identify a plant from an encoder log
(:mod:`cruise_smc.design.identify`), tune the cruise speed for the worst case
(:mod:`cruise_smc.design.tune`), and the Markdown reports of the CLI
(:mod:`cruise_smc.design.report`; logs in :mod:`cruise_smc.design.log`)."""

from .identify import MODELS, Identification, identify, propagate
from .log import EncoderLog, read_log
from .tune import OUTCOMES, Scenarios, TuneResult, tune

__all__ = [
    "MODELS",
    "OUTCOMES",
    "EncoderLog",
    "Identification",
    "Scenarios",
    "TuneResult",
    "identify",
    "propagate",
    "read_log",
    "tune",
]
