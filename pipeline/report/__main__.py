"""``python -m pipeline.report``: see :mod:`pipeline.report.cli`."""

import gc
import sys

from pipeline.report.cli import main

code = main()
# The report is written: the interpreter's last collection at exit, over pandas',
# pyarrow's and matplotlib's objects, took 0.75 s after the "done in" line. Frozen objects
# are left for the exit to drop unvisited (0.08 s).
gc.freeze()
sys.exit(code)
