"""Frozen backbone feature extraction speed at 512x288, on the default runtime and, for comparison in
the same run, on eager PyTorch. Run: python benchmarks/backbone_features.py"""

from rivervln.bench import backbone_features

if __name__ == "__main__":
    for runtime in ("auto", "torch", "auto"):
        for line in backbone_features(images=128, runtime=runtime):
            print(line)
