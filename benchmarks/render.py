"""Renderer speed: RGB + instance ids + grounding boxes at 512x288 and 1280x720 (median fps, >=200 frames).

Run: python benchmarks/render.py
"""

from rivervln.bench import run

if __name__ == "__main__":
    for line in run("render"):
        print(line)
