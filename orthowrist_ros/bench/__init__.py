"""Benchmarks: wall-clock measurements of this machine, not tests (`orthowrist bench ...`).

pipeline (the 1 kHz chain through bringup.Suite, its probe in probe.py, the bare floor chain
in floor_chain.py), wakeup (an empty rclpy process, busy-loop gaps), model (the vectorised and
scalar model paths), plant (the simulator's error against its substeps), recorder (the bag
writer under a synthetic load).
"""
