"""ArUco marker textures and their quad meshes (pure: OpenCV and files, no pybullet).

A marker of side ``size`` (the black square, m) is drawn on a quad of side
``size * (1 + 2 * BORDER_CELLS / 6)``: the 4x4 dictionary's 6x6-cell square plus a white quiet
zone of ``BORDER_CELLS`` cells each side, so detectors find it. The quad lies in its local xy
plane (z up), centred on its origin, the marker's x axis along local +x (ArUco corner order:
top-left, top-right, bottom-right, bottom-left seen from above with local +y "up").
The EGL renderer needs one mesh file per textured marker, so every marker gets its own OBJ.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

BORDER_CELLS = 1  # white cells around the 6x6-cell marker
PIXELS_PER_CELL = 16


def dictionary(name: str = "DICT_4X4_50"):
    """The OpenCV ArUco dictionary by name; a clear error for an unknown one."""
    if not hasattr(cv2.aruco, name):
        raise ValueError(f"unknown ArUco dictionary {name!r} (expected a cv2.aruco name such as DICT_4X4_50)")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def marker_image(marker_id: int, dictionary_name: str = "DICT_4X4_50") -> np.ndarray:
    """RGB uint8 texture: the marker (black border included) inside a white quiet zone."""
    cells = 6
    side = cells * PIXELS_PER_CELL
    img = cv2.aruco.generateImageMarker(dictionary(dictionary_name), int(marker_id), side)
    pad = BORDER_CELLS * PIXELS_PER_CELL
    img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return np.repeat(img[:, :, None], 3, axis=2)


def quad_side(size: float) -> float:
    """Side (m) of the textured quad of a marker whose black square has side ``size``."""
    return size * (1.0 + 2.0 * BORDER_CELLS / 6.0)


def marker_corners_local(size: float) -> np.ndarray:
    """(4, 3) corners of the black square in the quad frame, ArUco order (TL, TR, BR, BL)."""
    h = 0.5 * size
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def write_marker_files(folder: Path, marker_id: int, size: float, tag: str,
                       dictionary_name: str = "DICT_4X4_50") -> tuple[Path, Path]:
    """Write the texture PNG and a unit-free OBJ quad (side ``quad_side(size)``); returns their paths.

    ``tag`` makes the file names unique (one mesh per marker for the EGL renderer).
    """
    folder = Path(folder)
    png = folder / f"marker_{tag}_{marker_id}.png"
    obj = folder / f"marker_{tag}_{marker_id}.obj"
    cv2.imwrite(str(png), cv2.cvtColor(marker_image(marker_id, dictionary_name), cv2.COLOR_RGB2BGR))
    h = 0.5 * quad_side(size)
    # texture v = 0 is the image's bottom row in OBJ; image top (row 0) goes to local +y
    obj.write_text(
        f"# ArUco {marker_id} quad\n"
        f"v {-h:.6f} {-h:.6f} 0\nv {h:.6f} {-h:.6f} 0\nv {h:.6f} {h:.6f} 0\nv {-h:.6f} {h:.6f} 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    return png, obj
