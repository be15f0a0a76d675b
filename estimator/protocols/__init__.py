"""Pure codecs shared by the onboard software and the emulators (the interface control document)."""
