"""Episodes per second (eval closed-loop) and routes per second (dataset build) against workers (1, 2),
local pool and Ray, worker start-up included. Run: python benchmarks/scaling.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("scaling"):
        print(line, flush=True)
