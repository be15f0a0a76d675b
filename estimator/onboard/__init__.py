"""The onboard program: main loop, config, telemetry."""
