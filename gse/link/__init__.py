"""The link: telemetry decoding into the models, UDP downlink and uplink, recording replay."""
