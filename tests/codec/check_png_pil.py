#!/usr/bin/python3
"""Independent PNG check for tests/codec: decodes every NAME.png in a folder with Pillow and compares
it sample by sample with NAME.raw (the expected image: native-endian samples, row-major). The PNG's
size and bit depth come from the file name: NAME = <label>_<width>x<height>_<bits>.
Prints one line per mismatch; exit status 1 if any, 0 if all match."""
import pathlib
import sys

import numpy as np
from PIL import Image

bad = 0
checked = 0
for png in sorted(pathlib.Path(sys.argv[1]).glob("*.png")):
    size, bits = png.stem.split("_")[-2:]
    width, height = (int(v) for v in size.split("x"))
    dtype = np.uint16 if bits == "16" else np.uint8
    expected = np.fromfile(png.with_suffix(".raw"), dtype=dtype).reshape(height, width)
    with Image.open(png) as im:
        im.load()
        got = np.array(im)
    if got.shape != expected.shape or not np.array_equal(got.astype(np.int64), expected.astype(np.int64)):
        print(f"{png.name}: mode {im.mode} shape {got.shape} differs from the expected {expected.shape} samples")
        bad += 1
    checked += 1
print(f"checked {checked} PNG files with Pillow {Image.__version__}, {bad} differ")
sys.exit(1 if bad or checked == 0 else 0)
