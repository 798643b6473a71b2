# Scenario 1 of Section 5: q_d = [sin 3t, cos 3t], tau_d = 1 + 0.5 sin(2 pi t), q(0) = [1, 2] rad.
# Every parameter not listed here has its default from fts_control/core/parameters.py (the
# paper's Section 5 values); docs/parameters.md lists them all.
/**:
  ros__parameters:
    scenario: 1
    initial_position: [1.0, 2.0]
    duration: 10.0
