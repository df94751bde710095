"""Frozen backbone feature extraction speed at 512x288. Run: python benchmarks/backbone_features.py"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("backbone_features"):
        print(line)
