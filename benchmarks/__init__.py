"""Side-by-side timings of redundancy, Pinocchio (with NumPy) and roboticstoolbox-python.

Run with ``python -m benchmarks [--json] [--quick]`` from the repository root
after ``pip install ".[bench]"``.
"""
