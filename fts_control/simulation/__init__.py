"""The in-process closed loop, its trace, a driver's sampling and the MuJoCo arm."""
