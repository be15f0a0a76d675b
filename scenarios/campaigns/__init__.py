"""Campaigns: many runs of a scenario (seeds, parameters), summarised."""
