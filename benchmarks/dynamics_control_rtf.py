"""Dynamics + 20 Hz control real-time factor (one core). Run: python benchmarks/dynamics_control_rtf.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("dynamics_control_rtf"):
        print(line)
