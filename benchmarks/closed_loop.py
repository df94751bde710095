"""Real-time factor of a full closed-loop episode, one process, with the backbone on its default runtime
and, for comparison in the same run, on eager PyTorch. Run: python benchmarks/closed_loop.py"""

from rivervln.bench import closed_loop

if __name__ == "__main__":
    for runtime in ("auto", "torch"):
        for line in closed_loop(runtime=runtime):
            print(line)
