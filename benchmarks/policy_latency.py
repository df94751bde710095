"""One policy decision with cached history features (batch 1, 1 thread). Run: python benchmarks/policy_latency.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("policy_latency"):
        print(line)
