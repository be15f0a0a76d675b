"""The Qt window and its panels (PySide6 + pyqtgraph)."""
