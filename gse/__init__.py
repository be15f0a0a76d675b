"""The Qt ground-support tool."""
