"""The collision correction of size estimates, for analysis code.

The functions live in :mod:`wospp_des.size_correction` (the size-estimation primitive
uses them, and primitives do not depend on the analysis package); this module
re-exports them under the analysis namespace.
"""

from wospp_des.size_correction import (
    DEFAULT_MARGIN,
    DEFAULT_MIN_QUIET,
    dead_time_rate,
    dead_time_size,
    model_initiation_rate,
    quiet_rate,
    quiet_size,
    quiet_size_se,
    quiet_threshold,
    residual_hazard,
    residual_hazard_one,
)

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_MIN_QUIET",
    "dead_time_rate",
    "dead_time_size",
    "model_initiation_rate",
    "quiet_rate",
    "quiet_size",
    "quiet_size_se",
    "quiet_threshold",
    "residual_hazard",
    "residual_hazard_one",
]
