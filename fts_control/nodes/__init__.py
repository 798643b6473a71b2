"""Thin rclpy adapters, one module per executable; the shared plumbing is in :mod:`.common`."""
