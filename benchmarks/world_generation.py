"""World generation time and spatial-query speed. Run: python benchmarks/world_generation.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("world_generation"):
        print(line)
