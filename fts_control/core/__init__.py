"""The paper's mathematics: numpy only, no ROS import.

Every function here is a *kernel*: a pure function of float64 arrays and scalars, compiled with
numba when it is installed (see :mod:`fts_control.core.jit`). The same compiled kernels run in the
in-process simulator and inside the ROS nodes, so both compute bit-identical numbers.
"""
