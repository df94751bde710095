"""Training throughput (samples/s) of each model's step on given features. Run: python benchmarks/train_throughput.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("train_throughput"):
        print(line)
