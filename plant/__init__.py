"""Vehicle physics: the paper's linear SISO plants and the nonlinear 6-DOF quadcopter.

Pure models only: no control laws, no clocks, no messaging.
"""

import os as _os

# Every matrix in this project is tiny (at most 16×16). A multi-threaded BLAS gains
# nothing on those and, on a loaded 2-core machine, its spinning worker threads made
# a 4×4 ``expm`` take 8 ms instead of 10 µs. Pin the pools to one thread before
# NumPy is first imported (``plant`` is imported before NumPy by every entry point);
# ``setdefault`` keeps a user's explicit choice.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")
