"""The report stage: statistics, tables and figures rebuilt from the stored trials alone.

Entry point ``python -m pipeline.report`` (:mod:`pipeline.report.cli`); :mod:`.build`
writes every output; :mod:`.select` picks what the figures show; :mod:`.tables` and
:mod:`.stats` compute the summary; :mod:`.markdown`, :mod:`.figures`, :mod:`.studies` and
:mod:`.trajectories` draw and write it.
"""
