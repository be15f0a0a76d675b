"""Slip research: the library histories on synthetic travel, drive corpora, the oracle ceiling, sweeps."""
