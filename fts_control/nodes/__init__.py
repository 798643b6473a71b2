"""Thin rclpy adapters, one module per executable (the list: :mod:`fts_control.nodes.executables`).

Importing the package does nothing else: signal handling is the process's
(:mod:`fts_control.nodes.process`), from the executable's start (:mod:`fts_control.nodes.entry_point`).
"""
