"""The [alarm] keys of the alarms as they were before they judged a filter of their own, for the tests
that compare with them or whose subject is not the alarms."""

from estimator.slip.filter import SlipFilterConfig

REPORTED_ALARMS = {"slip_rate_tau_s": 0.0, "slip_accel_noise": SlipFilterConfig().slip_accel_noise,
                   "stuck_sigmas": 0.0, "warning_sigmas": 0.0}
"""[alarm] keys that make the alarms judge the reported slip filter, without the evidence gates."""
