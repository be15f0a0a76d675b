"""The paper's sections 3 and 4 reproduced: Table 3 (a standing scan under attitude errors), Figure 5
(a moving rover's reconstruction without and with compensation), Figure 9 (Experiments 1 and 2), and
the attitude refined by the scans against the sensor's bound (refine)."""
