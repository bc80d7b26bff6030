"""Contour servoing's LeafSystems and their pure numpy math.

BLAS threads are set once here, for every entry point (scripts, benchmarks, notebooks,
tests, sweep workers): the servo's matrices are tiny (2K x (M+1)), where a second
OpenBLAS thread only costs, and under load (another process on the cores) numpy's and
OpenCV's OpenBLAS pools, 2 threads each, make a step 100x slower. The number is
``CONTOUR_SERVO_BLAS_THREADS`` (default 1): put in the environment before numpy loads
(so that worker processes inherit it) and applied with threadpoolctl to the BLAS
libraries already loaded (numpy's, and OpenCV's own, loaded here for that).
"""

import os

BLAS_THREADS = int(os.environ.get("CONTOUR_SERVO_BLAS_THREADS", "1"))
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, str(BLAS_THREADS))

import cv2  # noqa: E402, F401  (its own OpenBLAS, so that the limit below reaches it)
import numpy  # noqa: E402, F401
from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(BLAS_THREADS)
