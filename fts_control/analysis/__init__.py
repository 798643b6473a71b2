"""Offline analysis: figures and reports from traces (simulated or read back from MCAP)."""
