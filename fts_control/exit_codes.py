"""Exit statuses of fts_control's executables and commands (one place; docs/topics.md, README)."""

EXIT_OK = 0
EXIT_FAILED = 1  # the run completed but failed its checks, or a node died
EXIT_PARAMETER_ERROR = 2  # invalid parameters or arguments, refused with one line
EXIT_BAD_INPUT = 2  # an unreadable recording or file, refused with one line
EXIT_DIVERGED = 3  # the simulated closed loop diverged
EXIT_MISMATCH = 4  # replay --check-controller: the controller does not reproduce the recording
EXIT_INTERRUPTED = 130  # stopped by Ctrl-C
