#!/usr/bin/env python3
"""Writes the committed seed corpora under fuzz/seeds/ (small, valid files of each format).
Seeds taken from ../shared (7-Scenes poses, the Temple *_par.txt, the network config, the golden
safetensors headers) are copied into the build folder by fuzz/CMakeLists.txt instead, since
shared data is never copied into the repository."""
import json, os, struct

root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "seeds")
SEP = "\n====\n"

def put(target, name, data):
    d = os.path.join(root, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

cams = [(1, "PINHOLE", 640, 480, [500.0, 500.0, 320.0, 240.0]), (2, "SIMPLE_RADIAL", 320, 240, [260.0, 160.0, 120.0, 0.01])]
imgs = [(1, [1, 0, 0, 0], [0, 0, 0], 1, "a.png", [(100.5, 80.25, 1), (200.0, 90.0, 2), (10.0, 10.0, -1)]),
        (2, [0.99, 0.0, 0.141, 0.0], [-0.5, 0, 0.1], 2, "b.png", [(60.0, 40.0, 1), (120.0, 45.0, 2)])]
pts = [(1, [0.1, 0.2, 3.0], [200, 100, 50], 0.4, [(1, 0), (2, 0)]), (2, [0.5, 0.3, 3.2], [10, 20, 30], 0.2, [(1, 1), (2, 1)])]

ct = "# Camera list\n" + "".join("%d %s %d %d %s\n" % (i, m, w, h, " ".join(repr(p) for p in ps)) for i, m, w, h, ps in cams)
it = "# Image list\n" + "".join("%d %s %s %d %s\n%s\n" % (i, " ".join(map(str, q)), " ".join(map(str, t)), c, n,
                                 " ".join("%r %r %d" % o for o in obs)) for i, q, t, c, n, obs in imgs)
pt = "# 3D point list\n" + "".join("%d %s %s %r %s\n" % (i, " ".join(map(str, x)), " ".join(map(str, rgb)), e,
                                   " ".join("%d %d" % tr for tr in track)) for i, x, rgb, e, track in pts)
put("colmap_text", "model.txt", ct + SEP + it + SEP + pt)
put("colmap_text", "empty_points.txt", ct + SEP + it + SEP + "# none\n")

ids = {"SIMPLE_PINHOLE": 0, "PINHOLE": 1, "SIMPLE_RADIAL": 2, "RADIAL": 3, "OPENCV": 4}
cb = struct.pack("<Q", len(cams)) + b"".join(struct.pack("<iiQQ", i, ids[m], w, h) + struct.pack("<%dd" % len(ps), *ps) for i, m, w, h, ps in cams)
ib = struct.pack("<Q", len(imgs))
for i, q, t, c, n, obs in imgs:
    ib += struct.pack("<i4d3di", i, *q, *t, c) + n.encode() + b"\0" + struct.pack("<Q", len(obs))
    ib += b"".join(struct.pack("<ddq", x, y, p) for x, y, p in obs)
pb = struct.pack("<Q", len(pts))
for i, x, rgb, e, track in pts:
    pb += struct.pack("<Q3d3Bd", i, *x, *rgb, e) + struct.pack("<Q", len(track)) + b"".join(struct.pack("<ii", a, b) for a, b in track)
put("colmap_binary", "model.bin", cb + SEP.encode() + ib + SEP.encode() + pb)

ply_ascii = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n3 0 1 2\n")
put("ply", "mesh_ascii.ply", ply_ascii)
hdr = ("ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
       "property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
       "property float confidence\nend_header\n").encode()
body = b"".join(struct.pack("<6f3Bf", *v) for v in [(0, 0, 1, 0, 0, 1, 9, 8, 7, 0.5), (1, 2, 3, 0, 1, 0, 1, 2, 3, 0.9)])
put("ply", "cloud_binary.ply", hdr + body)

def safetensors(tensors, meta=None):
    h, off, blob = {}, 0, b""
    if meta: h["__metadata__"] = meta
    for name, (dt, shape, data) in sorted(tensors.items()):
        h[name] = {"dtype": dt, "shape": shape, "data_offsets": [off, off + len(data)]}
        off += len(data); blob += data
    t = json.dumps(h); t += " " * ((8 - len(t) % 8) % 8)
    return struct.pack("<Q", len(t)) + t.encode() + blob
put("safetensors", "small.safetensors", safetensors({"a.weight": ("F32", [2, 3], struct.pack("<6f", *range(6))),
                                                     "b": ("I64", [2], struct.pack("<2q", 1, -1)), "c": ("U8", [0], b"")}, {"k": "v"}))

manifest = {"version": 1, "stages": {"ingest": {"status": "done", "key": "0123", "version": 1, "params": {"every": 1},
            "outputs": {"ingest/frames.json": "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"}},
            "core": {"status": "failed", "message": "x"}}}
put("manifest", "manifest.json", json.dumps(manifest, indent=1))

put("dataset_text", "transforms.json", b"\x03" + json.dumps({"camera_angle_x": 0.9, "frames": [
    {"file_path": "a.png", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 2], [0, 0, 0, 1]]}]}).encode())
put("dataset_text", "plain.txt", b"\x04" + b"a.png 1 0 0 0 0 1 0 0 0 0 1 0\n")
put("dataset_text", "tum.txt", b"\x02" + ("# rgb\n1.0 a.png\n" + SEP + "# gt\n1.0 0 0 0 0 0 0 1\n" + SEP + "525 525 319.5 239.5\n").encode())
put("dataset_text", "dtu.txt", b"\x05" + b"extrinsic\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n\nintrinsic\n500 0 3\n0 500 2\n0 0 1\n\n425 2.5\n")
put("dataset_text", "middlebury.txt", b"\x00" + b"1\na.png 500 0 3 0 500 2 0 0 1 1 0 0 0 1 0 0 0 1 0 0 0\n")
npy_hdr = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }"
npy_hdr += " " * (63 - len(npy_hdr)) + "\n"
put("dataset_text", "array.npy", b"\x06" + b"\x93NUMPY\x01\x00" + struct.pack("<H", len(npy_hdr)) + npy_hdr.encode() + struct.pack("<4f", 1, 2, 3, 4))
print("seeds written to", root)
