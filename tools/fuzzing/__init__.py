"""Fuzzing of the project's decoders: the targets (tools/fuzzing/targets.py) and the seeded mutator
(tools/fuzzing/mutate.py) that both ``make fuzz`` (tools/fuzz.py) and the property tests (tests/fuzz/) use."""
