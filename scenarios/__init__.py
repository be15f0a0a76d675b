"""Scenario files, loader, criteria, runner, reproductions and the rover-bench command."""
