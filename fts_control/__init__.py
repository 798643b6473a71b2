"""fts_control: the fixed-time sliding-mode controller of Nie et al. (Axioms 2023, 12, 883) for ROS 2."""

__version__ = "0.1.0"
