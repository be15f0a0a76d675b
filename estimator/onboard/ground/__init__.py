"""The onboard's ground link, opened by the app alone: telemetry packets out (telemetry_out, over the
link's UDP downlink), authenticated commands in (link), and their execution for one run (session)."""
