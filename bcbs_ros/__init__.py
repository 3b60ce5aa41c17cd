"""bcbs_ros: onboard cooperative replanning of fixed-wing UAV teams (Bezier curve-based shaping).

The numerical core lives in :mod:`bcbs_ros.core` (numpy/scipy only); the ROS 2 adapters in
:mod:`bcbs_ros.ros`.
"""
import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
