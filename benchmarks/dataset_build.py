"""Dataset build throughput: a `small` build with 2 workers (samples/s, frames/s), extrapolated to `paper`.

Run: python benchmarks/dataset_build.py
"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("dataset_build"):
        print(line)
