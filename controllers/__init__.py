"""The autonomy side: the reference system's estimators, MPC and mission logic.

``ReferencePolicy`` consumes only the environment's ``sensors`` observation and the public
calibration; see :mod:`controllers.reference_policy`.
"""

from controllers.reference_policy import ReferencePolicy, ReferencePolicyConfig

__all__ = ["ReferencePolicy", "ReferencePolicyConfig"]
