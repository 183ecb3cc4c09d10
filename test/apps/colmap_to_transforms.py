#!/usr/bin/env python3
"""Rewrites a COLMAP capture with a text model (gsscale-synth --text) as a Blender or nerfstudio capture of
the same images and cameras, for the end-to-end tests: the same views under another format must score a
model the same.

  colmap_to_transforms.py SRC DST blender TEST_EVERY
      DST/transforms_train.json, transforms_test.json (camera_angle_x; file_path without extension) and
      DST/train/, DST/test/: every TEST_EVERY-th image by name is a test frame, as gsscale-train's
      --test-every splits the COLMAP capture. Needs one PINHOLE camera with fx = fy and cx, cy at the centre.
  colmap_to_transforms.py SRC DST nerfstudio TEST_EVERY
      DST/transforms.json (the file's intrinsics, train_filenames / test_filenames) and DST/images/.

Poses: COLMAP's world-to-camera (OpenCV axes) inverted to camera-to-world, then the camera's Y and Z axes
flipped to OpenGL's.
"""
import json
import math
import os
import shutil
import sys


def read_model(sparse):
    cams = {}
    for line in open(os.path.join(sparse, "cameras.txt")):
        if line.startswith("#") or not line.strip():
            continue
        t = line.split()
        cams[int(t[0])] = (t[1], int(t[2]), int(t[3]), [float(x) for x in t[4:]])
    images = []
    lines = [l for l in open(os.path.join(sparse, "images.txt")) if not l.startswith("#")]
    for i in range(0, len(lines), 2):
        t = lines[i].split()
        if not t:
            continue
        q = [float(x) for x in t[1:5]]
        tv = [float(x) for x in t[5:8]]
        images.append((" ".join(t[9:]), q, tv, int(t[8])))
    return cams, sorted(images)


def camera_to_world_gl(q, t):
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    R = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    centre = [-sum(R[k][r] * t[k] for k in range(3)) for r in range(3)]
    flip = [1, -1, -1]
    rows = [[R[c][r] * flip[c] for c in range(3)] + [centre[r]] for r in range(3)]  # R^T, columns flipped
    return rows + [[0, 0, 0, 1]]


def main():
    src, dst, fmt, test_every = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    sparse = os.path.join(src, "sparse", "0")
    cams, images = read_model(sparse)
    os.makedirs(dst, exist_ok=True)
    frames = {"train": [], "test": []}
    for i, (name, q, t, cam_id) in enumerate(images):
        split = "test" if test_every > 0 and i % test_every == 0 else "train"
        folder = split if fmt == "blender" else "images"
        os.makedirs(os.path.join(dst, folder), exist_ok=True)
        shutil.copy(os.path.join(src, "images", name), os.path.join(dst, folder, name))
        stem = os.path.splitext(name)[0]
        path = "./%s/%s" % (folder, stem) if fmt == "blender" else "images/" + name
        frames[split].append({"file_path": path, "transform_matrix": camera_to_world_gl(q, t)})
    model, w, h, p = cams[images[0][3]]
    if fmt == "blender":
        assert model == "PINHOLE" and p[0] == p[1] and p[2] == w / 2 and p[3] == h / 2, (model, p)
        angle = 2 * math.atan(w / (2 * p[0]))
        for split in ("train", "test"):
            with open(os.path.join(dst, "transforms_%s.json" % split), "w") as f:
                json.dump({"camera_angle_x": angle, "frames": frames[split]}, f, indent=1)
    else:
        assert model == "PINHOLE", model
        doc = {"camera_model": "PINHOLE", "fl_x": p[0], "fl_y": p[1], "cx": p[2], "cy": p[3], "w": w, "h": h,
               "frames": frames["train"] + frames["test"],
               "train_filenames": [f["file_path"] for f in frames["train"]],
               "test_filenames": [f["file_path"] for f in frames["test"]]}
        with open(os.path.join(dst, "transforms.json"), "w") as f:
            json.dump(doc, f, indent=1)


if __name__ == "__main__":
    main()
