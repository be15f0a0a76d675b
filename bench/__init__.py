"""The PyBullet world: terrain, rover, sensors, clock, truth; HIL orchestration."""
