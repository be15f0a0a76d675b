"""The reference map of paper section 5: crossing profiles, their local fit, the height grid and its cells."""
