# Scenario 2 of Section 5 (eq 62): exponential references, tau_d with a 100 Hz component, and
# the FTSC gains "reset" to K4 = diag(2, 2). The paper gives no initial state: q(0) = [0, 0] rad,
# dq(0) = 0 (docs/paper-gaps.md).
/**:
  ros__parameters:
    scenario: 2
    initial_position: [0.0, 0.0]
    compensator:
      k4: [2.0, 2.0]
    duration: 10.0
