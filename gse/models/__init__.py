"""The GSE models in plain Python (no Qt): alarms, telemetry store, trend, scenario results."""
