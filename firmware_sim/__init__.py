"""Device emulators speaking the real wire protocols on virtual ports."""
