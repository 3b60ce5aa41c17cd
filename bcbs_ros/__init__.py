"""bcbs_ros: onboard cooperative replanning of fixed-wing UAV teams (Bezier curve-based shaping).

The numerical core lives in :mod:`bcbs_ros.core` (numpy/scipy; PyYAML for scenario files); the ROS 2 adapters in
:mod:`bcbs_ros.ros`.
"""
import logging
import os

# The solver's matrices are small (at most a few hundred rows by ~100 columns). OpenBLAS
# threads cost far more than they save there, and on a loaded onboard computer with few
# cores their spinning makes a solve many times slower.
# setdefault: an explicit user setting wins. Takes effect only if numpy is not imported yet.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
