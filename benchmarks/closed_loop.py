"""Real-time factor of a full closed-loop episode, one process. Run: python benchmarks/closed_loop.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("closed_loop"):
        print(line)
