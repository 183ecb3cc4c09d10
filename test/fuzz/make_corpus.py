#!/usr/bin/env python3
"""Regenerates the fuzz seed corpora in test/fuzz/corpus/ from ../shared/data (small, deterministic).

  colmap_binary/, colmap_text/: the book (SIMPLE_RADIAL and undistorted PINHOLE) and statuette models cut
      down to 3 images x 60 keypoints and the points whose tracks stay inside them, in the fuzz drivers'
      container format (see fuzz_common.h: two little-endian u32 lengths, then cameras, images, points3D).
  ply/: both shared PLYs cut to their first 200 vertices (binary), 20 vertices as ASCII and as big-endian,
      and a header-only file whose count promises a body that is not there.
  npy/: a few small golden arrays (f4, f8, i4/i8, u1, scalar/1-D/2-D/3-D).
  ply/ also: a plain point cloud (x y z, red green blue uchar) in binary and ASCII, as nerfstudio's
      ply_file_path names, for read_ply_points.
  image/: small images for the training decode (core/image_decode.h), made with oiiotool: the book's first
      frame at 16x9 as JPEG (and cut short, with bytes after its end, with an IPTC block larger than its
      APP13 segment), the lego's first frame at 12x12 as
      RGBA, grey and 16-bit PNG.
  transforms/: the lego scene's transforms_train.json cut to 3 frames, the same frames as a nerfstudio
      transforms.json with per-frame intrinsics, distortion, split lists and ply_file_path, and a minimal
      nerfstudio file.
Usage: test/fuzz/make_corpus.py [SHARED_DATA_DIR]
"""
import json
import os
import shutil
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "..", "shared", "data")
OUT = os.path.join(HERE, "corpus")

MODELS = {0: ("SIMPLE_PINHOLE", 3), 1: ("PINHOLE", 4), 2: ("SIMPLE_RADIAL", 4), 3: ("RADIAL", 5), 4: ("OPENCV", 8)}


def read_model(d):
    cams, images, points = [], [], []
    b = open(os.path.join(d, "cameras.bin"), "rb").read()
    (n,), o = struct.unpack_from("<Q", b, 0), 8
    for _ in range(n):
        cid, mid, w, h = struct.unpack_from("<iiQQ", b, o)
        o += 24
        k = MODELS[mid][1]
        params = struct.unpack_from("<%dd" % k, b, o)
        o += 8 * k
        cams.append((cid, mid, w, h, params))
    b = open(os.path.join(d, "images.bin"), "rb").read()
    (n,), o = struct.unpack_from("<Q", b, 0), 8
    for _ in range(n):
        iid, = struct.unpack_from("<I", b, o)
        q = struct.unpack_from("<4d", b, o + 4)
        t = struct.unpack_from("<3d", b, o + 36)
        cid, = struct.unpack_from("<I", b, o + 60)
        o += 64
        e = b.index(b"\0", o)
        name = b[o:e].decode()
        o = e + 1
        np_, = struct.unpack_from("<Q", b, o)
        o += 8
        pts = [struct.unpack_from("<ddq", b, o + 24 * i) for i in range(np_)]
        o += 24 * np_
        images.append([iid, q, t, cid, name, pts])
    b = open(os.path.join(d, "points3D.bin"), "rb").read()
    (n,), o = struct.unpack_from("<Q", b, 0), 8
    for _ in range(n):
        pid, x, y, z, r, g, bb, err, tl = struct.unpack_from("<Q3d3BdQ", b, o)
        o += 43 + 8
        track = [struct.unpack_from("<II", b, o + 8 * i) for i in range(tl)]
        o += 8 * tl
        points.append([pid, (x, y, z), (r, g, bb), err, track])
    return cams, images, points


def shrink(model, n_images=3, n_kp=60):
    cams, images, points = model
    images = sorted(images, key=lambda im: im[4])[:n_images]
    kept = {im[0] for im in images}
    out_points = []
    for pid, xyz, rgb, err, track in points:
        tr = [(i, k) for i, k in track if i in kept and k < n_kp]
        if tr:
            out_points.append([pid, xyz, rgb, err, tr])
    live = {p[0] for p in out_points}
    for im in images:
        im[5] = [(x, y, p if p in live else -1) for x, y, p in im[5][:n_kp]]
    used = {im[3] for im in images}
    cams = [c for c in cams if c[0] in used]
    return cams, images, out_points


def to_bin(model):
    cams, images, points = model
    c = struct.pack("<Q", len(cams)) + b"".join(
        struct.pack("<iiQQ", cid, mid, w, h) + struct.pack("<%dd" % len(p), *p) for cid, mid, w, h, p in cams)
    i = struct.pack("<Q", len(images))
    for iid, q, t, cid, name, pts in images:
        i += struct.pack("<I4d3dI", iid, *q, *t, cid) + name.encode() + b"\0" + struct.pack("<Q", len(pts))
        i += b"".join(struct.pack("<ddq", *p) for p in pts)
    p = struct.pack("<Q", len(points))
    for pid, xyz, rgb, err, tr in points:
        p += struct.pack("<Q3d3BdQ", pid, *xyz, *rgb, err, len(tr)) + b"".join(struct.pack("<II", *e) for e in tr)
    return c, i, p


def to_txt(model):
    cams, images, points = model
    r = repr
    c = "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    c += "".join("%d %s %d %d %s\n" % (cid, MODELS[mid][0], w, h, " ".join(map(r, p))) for cid, mid, w, h, p in cams)
    i = "# Image list with two lines of data per image:\n"
    for iid, q, t, cid, name, pts in images:
        i += "%d %s %s %d %s\n" % (iid, " ".join(map(r, q)), " ".join(map(r, t)), cid, name)
        i += " ".join("%r %r %d" % p for p in pts) + "\n"
    p = "# 3D point list with one line of data per point:\n"
    for pid, xyz, rgb, err, tr in points:
        p += "%d %s %d %d %d %r %s\n" % (pid, " ".join(map(r, xyz)), *rgb, err, " ".join("%d %d" % e for e in tr))
    return c.encode(), i.encode(), p.encode()


def container(parts):
    c, i, p = parts
    return struct.pack("<II", len(c), len(i)) + c + i + p


def reset(name):
    d = os.path.join(OUT, name)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    return d


def colmap():
    db, dt = reset("colmap_binary"), reset("colmap_text")
    for label, rel in [("book", "colmap/book/sparse/0"), ("book_undistorted", "colmap/book/undistorted/sparse"),
                       ("statuette", "colmap/statuette/sparse/0")]:
        m = shrink(read_model(os.path.join(SHARED, rel)))
        open(os.path.join(db, label), "wb").write(container(to_bin(m)))
        open(os.path.join(dt, label), "wb").write(container(to_txt(m)))
    # The one-image, one-point minimum.
    m = shrink(read_model(os.path.join(SHARED, "colmap/book/undistorted/sparse")), n_images=1, n_kp=8)
    open(os.path.join(db, "minimal"), "wb").write(container(to_bin(m)))
    open(os.path.join(dt, "minimal"), "wb").write(container(to_txt(m)))


def ply():
    d = reset("ply")
    for f in sorted(os.listdir(os.path.join(SHARED, "ply"))):
        if not f.endswith(".ply"):
            continue
        data = open(os.path.join(SHARED, "ply", f), "rb").read()
        end = data.index(b"end_header\n") + len(b"end_header\n")
        header = data[:end].decode()
        props = [l.split()[2] for l in header.splitlines() if l.startswith("property")]
        assert all(l.split()[1] == "float" for l in header.splitlines() if l.startswith("property"))
        stride = 4 * len(props)
        count = int([l for l in header.splitlines() if l.startswith("element vertex")][0].split()[2])
        stem = "sh3" if "_sh3_" in f else "sh0"

        def with_count(n, fmt="binary_little_endian"):
            h = header.replace("element vertex %d" % count, "element vertex %d" % n)
            return h.replace("format binary_little_endian", "format " + fmt).encode()

        open(os.path.join(d, stem + "_200"), "wb").write(with_count(200) + data[end:end + 200 * stride])
        rows = [struct.unpack_from("<%df" % len(props), data, end + k * stride) for k in range(20)]
        ascii_body = "".join(" ".join("%.9g" % v for v in row) + "\n" for row in rows).encode()
        open(os.path.join(d, stem + "_ascii20"), "wb").write(with_count(20, "ascii") + ascii_body)
        be = b"".join(struct.pack(">%df" % len(props), *row) for row in rows)
        open(os.path.join(d, stem + "_be20"), "wb").write(with_count(20, "binary_big_endian") + be)
        open(os.path.join(d, stem + "_header_only"), "wb").write(data[:end])
    # A plain point cloud (the first 20 Gaussians' centres, colours from their index).
    data = open(os.path.join(SHARED, "ply", sorted(f for f in os.listdir(os.path.join(SHARED, "ply")) if f.endswith(".ply"))[0]), "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    nprops = sum(1 for l in data[:end].decode().splitlines() if l.startswith("property"))
    pts = [struct.unpack_from("<3f", data, end + k * 4 * nprops) for k in range(20)]
    head = "ply\nformat %s 1.0\nelement vertex 20\nproperty float x\nproperty float y\nproperty float z\n" \
           "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    body = b"".join(struct.pack("<3f3B", *p, 10 * k % 256, 7 * k % 256, 255 - k) for k, p in enumerate(pts))
    open(os.path.join(d, "points_20"), "wb").write((head % "binary_little_endian").encode() + body)
    text = "".join("%.9g %.9g %.9g %d %d %d\n" % (p + (10 * k % 256, 7 * k % 256, 255 - k)) for k, p in enumerate(pts))
    open(os.path.join(d, "points_ascii20"), "wb").write((head % "ascii" + text).encode())


def transforms():
    d = reset("transforms")
    lego = json.load(open(os.path.join(SHARED, "nerf_synthetic", "lego", "transforms_train.json")))
    frames = lego["frames"][:3]
    blender = {"camera_angle_x": lego["camera_angle_x"], "frames": frames}
    open(os.path.join(d, "blender_lego3"), "w").write(json.dumps(blender, indent=1))
    ns_frames = []
    for k, f in enumerate(frames):
        frame = {"file_path": "images/frame_%05d.png" % k, "transform_matrix": f["transform_matrix"]}
        if k == 1:
            frame.update({"fl_x": 1000.5, "w": 640, "h": 480, "cx": 320, "cy": 240, "k1": 0.02})
        ns_frames.append(frame)
    ns = {"camera_model": "OPENCV", "fl_x": 1111.1, "fl_y": 1111.1, "cx": 399.5, "cy": 400.5, "w": 800, "h": 800,
          "k1": -0.01, "k2": 0.002, "p1": 0.0001, "p2": -0.0002, "ply_file_path": "sparse_pc.ply",
          "applied_transform": [[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0]],
          "train_filenames": ["images/frame_00000.png", "./images/frame_00002.png"],
          "test_filenames": ["images/frame_00001.png"], "frames": ns_frames}
    open(os.path.join(d, "nerfstudio_split"), "w").write(json.dumps(ns, indent=1))
    minimal = {"fl_x": 10, "fl_y": 10, "cx": 5, "cy": 5, "w": 10, "h": 10,
               "frames": [{"file_path": "a.png", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]}
    open(os.path.join(d, "nerfstudio_minimal"), "w").write(json.dumps(minimal))


def npy():
    d = reset("npy")
    for rel in ["small_raster/Ks.npy", "small_raster/image_wh.npy", "small_raster/isect_offsets.npy",
                "small_raster/source_rgb_u8.npy", "small_raster/background.npy", "small_raster/depth_order.npy",
                "garden_projection/viewmats.npy", "small_raster/early_stop.npy"]:
        src = os.path.join(SHARED, "golden", rel)
        shutil.copyfile(src, os.path.join(d, rel.replace("/", "_")))


def image():
    import subprocess
    d = reset("image")
    book = os.path.join(SHARED, "colmap", "book", "images", "frame_0000.jpg")
    lego = os.path.join(SHARED, "nerf_synthetic", "lego", "train", "r_0.png")
    run = lambda *args: subprocess.run(["oiiotool", *args], check=True)
    run(book, "--resize", "16x9", "-o", os.path.join(d, "book.jpg"))
    run(lego, "--resize", "12x12", "-o", os.path.join(d, "lego_rgba.png"))
    run(lego, "--resize", "12x12", "--ch", "R", "-o", os.path.join(d, "lego_grey.png"))
    run(lego, "--resize", "12x12", "-d", "uint16", "-o", os.path.join(d, "lego_rgba16.png"))
    jpeg = open(os.path.join(d, "book.jpg"), "rb").read()
    open(os.path.join(d, "book_truncated.jpg"), "wb").write(jpeg[: len(jpeg) // 2])
    open(os.path.join(d, "book_trailing.jpg"), "wb").write(jpeg + b"appended video")
    # A PNG text chunk claiming 1 GiB in a 1 KB file: libpng allocates the claimed length before reading
    # (the fuzzer's out-of-memory finding); check_png_chunks refuses the file first.
    png = open(os.path.join(d, "lego_grey.png"), "rb").read()
    ihdr_end = 8 + 12 + 13
    huge = struct.pack(">I", (1 << 30) + 32) + b"tEXtcomment\0" + b"x" * 16
    open(os.path.join(d, "lego_huge_chunk.png"), "wb").write(png[:ihdr_end] + huge + png[ihdr_end:])
    # A Photoshop APP13 segment whose IPTC block claims 185 bytes where 5 follow, the first of them a dataset
    # header claiming 180: OpenImageIO 2.4 copies those 180 bytes from past the segment (the fuzzer's
    # finding); check_jpeg_headers refuses the file first.
    payload = b"Photoshop 3.0\0" + b"8BIM" + b"\x04\x04" + b"\0\0\0\0" + struct.pack(">H", 185) + b"\x1c\x02\x41\x00\xb4"
    app13 = b"\xff\xed" + struct.pack(">H", 2 + len(payload)) + payload
    open(os.path.join(d, "book_iptc_overread.jpg"), "wb").write(jpeg[:2] + app13 + jpeg[2:])
    # The same segment behind bytes that are no marker (and a stuffed FF 00): libjpeg skips them and reads
    # it, so check_jpeg_headers must walk the markers as libjpeg does (the fuzzer's second finding).
    garbage = b"\x00\x13\x92\x02\xff\x00\x01"
    open(os.path.join(d, "book_iptc_behind_garbage.jpg"), "wb").write(jpeg[:2] + garbage + app13 + jpeg[2:])


colmap()
ply()
npy()
transforms()
image()
