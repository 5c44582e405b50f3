"""Orchestration: sweeps of trials (pipeline.run) and the report (pipeline.report)."""
