"""The onboard's ground link, opened by the app alone: telemetry packets out (telemetry_out, over the
link's UDP downlink), authenticated commands in (link), their execution for one run (session) and
what each does to the app (commands)."""
