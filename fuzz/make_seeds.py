#!/usr/bin/env python3
"""Writes the text and NIfTI seed files of fuzz/corpus (the binary protocol and mask seeds come
from build-fuzz/bin/fuzz-make-seeds). Seeds whose harness reads a leading option byte get it
first. Gaze seeds are the first lines of tests/data/gaze (one per reader); volume and NIfTI
seeds follow tests/renderer/test_renderer_volume.cpp.  Run: fuzz/make_seeds.py"""
import pathlib
import struct
import zlib

root = pathlib.Path(__file__).resolve().parent
corpus = root / "corpus"
gaze_data = root.parent / "tests" / "data" / "gaze"


def write(target, name, data):
    d = corpus / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


# Gaze: option byte (bit 0 strict, bits 1-2 eye, bit 3 screen size), then up to 30 lines.
for f in sorted(gaze_data.iterdir()):
    if f.suffix not in (".tsv", ".asc", ".csv"):
        continue
    lines = f.read_bytes().splitlines(keepends=True)[:30]
    for opt in (0, 9):
        write("gaze", f"{f.stem}-o{opt}", bytes([opt]) + b"".join(lines))

# Volume descriptors: extension byte (0 .dat, 1 .mhd, 2 .mha), then the text. data.raw is the
# harness' 4x4x4 (128-byte) file.
write("volume_header", "dat-u8", b"\x00ObjectFileName: data.raw\nResolution: 4 4 4\nSliceThickness: 1 1 2\nFormat: UCHAR\n")
write("volume_header", "dat-u16-big", b"\x00ObjectFileName: data.raw\nResolution: 4 4 4\nFormat: USHORT\nEndianness: BIG\n")
write("volume_header", "mhd-u8", b"\x01ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementSpacing = 1 1 1.5\n"
      b"ElementType = MET_UCHAR\nElementDataFile = data.raw\n")
write("volume_header", "mhd-short-msb", b"\x01ObjectType = Image\nNDims = 3\nDimSize = 4 4 2\nElementType = MET_SHORT\n"
      b"ElementByteOrderMSB = True\nElementDataFile = data.raw\n")
local = bytes(range(8)) * 2  # 2x2x2 shorts
write("volume_header", "mha-local-short", b"\x02ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementSpacing = 0.5 0.5 1\n"
      b"ElementType = MET_SHORT\nElementByteOrderMSB = True\nElementDataFile = LOCAL\n" + local)
packed = zlib.compress(bytes(range(27)))
write("volume_header", "mha-local-zlib", b"\x02ObjectType = Image\nNDims = 3\nDimSize = 3 3 3\nElementType = MET_UCHAR\n"
      b"CompressedData = True\nCompressedDataSize = " + str(len(packed)).encode() + b"\nElementDataFile = LOCAL\n" + packed)


def nifti(dims, datatype, bitpix, voxels, slope=0.0, inter=0.0, big=False):
    e = ">" if big else "<"
    b = bytearray(352)
    struct.pack_into(e + "i", b, 0, 348)
    struct.pack_into(e + "8h", b, 40, 3, *dims, 1, 1, 1, 1)
    struct.pack_into(e + "hh", b, 70, datatype, bitpix)
    struct.pack_into(e + "8f", b, 76, 1, 0.5, 1.0, 2.0, 1, 1, 1, 1)
    struct.pack_into(e + "fff", b, 108, 352.0, slope, inter)
    b[344:348] = b"n+1\0"
    return bytes(b) + voxels


# NIfTI: byte 0 bit 0 says the harness gzips the rest (.nii.gz).
write("nifti", "u8", b"\x00" + nifti((3, 2, 2), 2, 8, bytes(range(12))))
write("nifti", "u8-gz", b"\x01" + nifti((3, 2, 2), 2, 8, bytes(range(12))))
write("nifti", "i16-scaled", b"\x00" + nifti((2, 2, 2), 4, 16, struct.pack("<8h", *range(-4, 4)), 2.0, 10.0))
write("nifti", "u16-big", b"\x00" + nifti((2, 2, 1), 512, 16, struct.pack(">4H", 1, 2, 300, 65535), big=True))
write("nifti", "f32", b"\x01" + nifti((2, 1, 2), 16, 32, struct.pack("<4f", 0.0, 0.25, -1.5, 3.0)))
write("nifti", "f64", b"\x00" + nifti((1, 2, 2), 64, 64, struct.pack("<4d", 0.0, 0.25, -1.5, 3.0)))
write("nifti", "i32", b"\x00" + nifti((2, 2, 1), 8, 32, struct.pack("<4i", -7, 0, 9, 1 << 20)))

# Transfer functions: byte 0 bit 0 JSON, bit 1 also looks the text up as a preset name.
write("transfer_function", "text", b"\x00# x r g b a\n0 0 0 0 0\n0.3 1 0.5 0 0.02\n0.7 1 1 1 0.4\n1 1 1 1 1\n")
write("transfer_function", "json-points", b'\x01{"points": [{"x": 0, "rgba": [0, 0, 0, 0]}, {"x": 0.2, "rgba": [1, 0.5, 0, 0.01]},'
      b' {"x": 1, "rgba": [1, 1, 1, 0.8]}]}')
write("transfer_function", "json-array", b"\x01[[0, 0, 0, 0, 0], [0.5, 0.2, 0.4, 1, 0.1], [1, 1, 1, 1, 1]]")
write("transfer_function", "preset", b"\x02bone")

# Wall layouts (no option byte).
write("layout", "nodes", '{"width": 64, "height": 32, "width_m": 2, "height_m": 1, "nodes": ['
      '{"name": "left", "x": 0, "y": 0, "width": 32, "height": 32}, {"name": "right", "x": 32, "y": 0, "width": 32, "height": 32}]}')
write("layout", "grid", '{"width": 10800, "height": 4096, "width_m": 6.0, "height_m": 2.25, "columns": 9, "rows": 1}')
