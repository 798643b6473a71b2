# fts-control montecarlo spec (docs/montecarlo.md). The question it answers: "how often does
# controller 1 settle within 1 s when the masses are off by +-30 % and tau_max is 150-250 N m?"
#   fts-control montecarlo --spec config/montecarlo_masses.yaml --runs 1000 --seed 1 --out DIR
# "Masses off by x" here: the true arm's link masses and rotor inertias are s times the paper's
# (one factor s for all of them), while the controller and the observer keep the paper's nominal
# model M0, C0, G0 (eq 17: 0.9 times the paper's arm). tau_max: one limit for both joints.
set:
  scenario: 1
  controller.variant: 1
true_arm_scale: {uniform: [0.7, 1.3]}
tau_max: {uniform: [150.0, 250.0]}
settle_within: 1.0
