#!/usr/bin/python3
"""Independent decode check (tests/codec, bench/codec_bench): decodes every NAME.png, NAME.tiff and
NAME.pgm in a folder with Pillow and compares it sample by sample with the expected image: NAME.raw
if present, else expected_<W>x<H>_<bits>.raw (native-endian samples, row-major). Size and bit depth
come from the name: NAME = <label>_<W>x<H>_<bits>. One line per mismatch; exit status 1 if any."""
import pathlib
import sys

import numpy as np
from PIL import Image

folder = pathlib.Path(sys.argv[1])
bad = 0
checked = 0
for path in sorted(p for ext in ("png", "tiff", "pgm") for p in folder.glob(f"*.{ext}")):
    size, bits = path.stem.split("_")[-2:]
    width, height = (int(v) for v in size.split("x"))
    raw = path.with_suffix(".raw")
    if not raw.exists():
        raw = folder / f"expected_{size}_{bits}.raw"
    dtype = np.uint16 if bits == "16" else np.uint8
    expected = np.fromfile(raw, dtype=dtype).reshape(height, width)
    with Image.open(path) as im:
        im.load()
        got = np.array(im)
    if got.shape != expected.shape or not np.array_equal(got.astype(np.int64), expected.astype(np.int64)):
        print(f"{path.name}: mode {im.mode} shape {got.shape} differs from the expected {expected.shape} samples")
        bad += 1
    checked += 1
print(f"checked {checked} files with Pillow {Image.__version__}: {checked - bad} identical, {bad} differ")
sys.exit(1 if bad or checked == 0 else 0)
