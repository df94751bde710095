"""Steady states (full thrust, one propeller, reverse) vs the published Otter equations."""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("vessel_steady_states"):
        print(line)
