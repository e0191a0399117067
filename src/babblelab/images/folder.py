"""A folder of photographs as an image source: ``DIR/<object>/*.png|jpg|jpeg``.

Each sub-folder is one object class, named by the folder. Files are listed in sorted order so
that a seeded split of the same folder is the same on every machine.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from babblelab.images.decode import ImageError, decode_image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def list_folder(directory: str | Path) -> dict[str, list[Path]]:
    """Image paths per object class; ImageError if the folder or a class in it has no images."""
    root = Path(directory)
    if not root.exists():
        raise ImageError(f"image folder {str(root)!r} does not exist")
    if not root.is_dir():
        raise ImageError(f"{str(root)!r} is not a folder (expected DIR/<object>/*.png)")
    classes = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not classes:
        raise ImageError(f"image folder {str(root)!r} has no object sub-folders (expected DIR/<object>/*.png)")
    listing = {}
    for folder in classes:
        files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ImageError(f"object folder {str(folder)!r} has no .png or .jpg images")
        listing[folder.name] = files
    return listing


def read_image(path: str | Path) -> np.ndarray:
    """One image file as RGB uint8; ImageError (naming the file) if it cannot be used."""
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ImageError(f"cannot read {str(path)!r}: {error.strerror}") from None
    try:
        return decode_image(data)
    except ImageError as error:
        raise ImageError(f"{str(path)!r}: {error}") from None


def load_folder(directory: str | Path) -> dict[str, list[np.ndarray]]:
    """Every image of the folder, decoded, per object class."""
    return {name: [read_image(p) for p in paths] for name, paths in list_folder(directory).items()}
