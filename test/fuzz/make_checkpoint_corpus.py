#!/usr/bin/env python3
"""Makes fuzz seeds for fuzz_checkpoint (corpus/checkpoint/) from real checkpoints written by gsscale-train.

Each checkpoint folder is cut to its first ROWS Gaussians (every array, and "gaussians" in state.json), its
dataset fingerprint is replaced by the one the fuzz target expects ("fuzz seed"), and the folder is packed
in the target's record format (see fuzz_checkpoint.cpp): u32 LE length + bytes per file, state.json first,
then the arrays in save order. A seed a few KB long, with every file valid.
Usage: test/fuzz/make_checkpoint_corpus.py ROWS NAME=CHECKPOINT_DIR...
  e.g. make_checkpoint_corpus.py 4 synth_sh1=/tmp/run/checkpoint synth_sh0=/tmp/run0/checkpoint
"""
import ast
import json
import os
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "corpus", "checkpoint")
ARRAYS = ["means", "quats", "log_scales", "opacity_logits", "sh_coeffs", "means_exp_avg", "means_exp_avg_sq",
          "quats_exp_avg", "quats_exp_avg_sq", "log_scales_exp_avg", "log_scales_exp_avg_sq", "opacity_exp_avg",
          "opacity_exp_avg_sq", "sh_exp_avg", "sh_exp_avg_sq", "grad2d_sum", "grad2d_count",
          "screen_size_max"]


def cut_npy(data, rows):
    """The .npy bytes holding the first `rows` rows of a version 1.0 little-endian C-order array."""
    assert data[:6] == b"\x93NUMPY" and data[6] == 1, "expected an npy 1.0 file"
    (hlen,) = struct.unpack_from("<H", data, 8)
    header = ast.literal_eval(data[10:10 + hlen].decode("latin1"))
    shape = list(header["shape"])
    row_values = 1
    for d in shape[1:]:
        row_values *= d
    body = data[10 + hlen:10 + hlen + rows * row_values * 4]
    shape[0] = rows
    text = "{'descr': '%s', 'fortran_order': False, 'shape': (%s), }" % (
        header["descr"], ", ".join(map(str, shape)) + ("," if len(shape) == 1 else ""))
    text += " " * ((64 - (10 + len(text) + 1) % 64) % 64) + "\n"
    return data[:8] + struct.pack("<H", len(text)) + text.encode("latin1") + body


def main():
    rows = int(sys.argv[1])
    os.makedirs(OUT, exist_ok=True)
    for arg in sys.argv[2:]:
        name, src = arg.split("=", 1)
        state = json.load(open(os.path.join(src, "state.json")))
        state["gaussians"] = rows
        state["dataset"] = "fuzz seed"
        files = [json.dumps(state, indent=2).encode() + b"\n"]
        files += [cut_npy(open(os.path.join(src, a + ".npy"), "rb").read(), rows) for a in ARRAYS]
        with open(os.path.join(OUT, name), "wb") as f:
            for blob in files:
                f.write(struct.pack("<I", len(blob)) + blob)
        print("%s: %d bytes" % (name, sum(4 + len(b) for b in files)))


if __name__ == "__main__":
    main()
