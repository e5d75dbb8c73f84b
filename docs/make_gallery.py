"""Render the README's gallery: one still per preset, at the moment that shows it best.

    python docs/make_gallery.py [NAME ...]

Writes ``docs/gallery/NAME.png`` (640 x 360) for the named presets, or for
all of them; each still is the frame at the time listed below (the preset's
own camera, seed and settings).
"""

import sys
from pathlib import Path

from PIL import Image

import engine

#: Seconds into each preset where its still is taken.
MOMENTS = {
    "fireworks": 3.6, "fountain": 5.0, "smoke": 8.0, "cloth": 4.0, "cloth_fold": 6.0, "flag": 3.0, "rope": 2.6,
    "confetti": 3.2, "sparks": 2.5, "dissolve": 1.6, "galaxy": 6.0, "tornado": 6.0, "waterfall": 3.0,
    "comet": 3.5,
}
SIZE = (640, 360)


def render_still(name: str, out: Path) -> Path:
    from engine.app.discovery import load_scene

    scene = load_scene(name)
    seconds = MOMENTS.get(name, scene.duration / 2)
    frame = max(1, round(seconds * scene.fps))
    for image in engine.frames(name, frame, size=SIZE):
        pass  # keep the last
    path = out / f"{name}.png"
    Image.fromarray(image).save(path)
    return path


def main(names: list[str]) -> None:
    from engine.app.discovery import builtin_names

    engine.init("auto")
    out = Path(__file__).parent / "gallery"
    out.mkdir(exist_ok=True)
    for name in names or builtin_names():
        print(render_still(name, out))


if __name__ == "__main__":
    main(sys.argv[1:])
