"""Ground tools: step grading and the paper's tables, offline flights, the tuners, the
robustness study, ``stepcmd`` and its ground link, the docs generator, and the ``fcu``
command's composition root (:mod:`tools.fcu_main`).

Importing plant first pins the BLAS thread pools to one thread before any tool imports
NumPy (see ``plant/__init__.py``): the tuners fly thousands of tiny closed loops, where
a spinning BLAS worker thread only competes for the cores.
"""

import plant as _plant  # noqa: F401
