#!/usr/bin/env python3
"""Writes a PyTorch checkpoint the way the official training code saves one, for the converter
test: the tensors of a safetensors file as float16, nested under "ema_model" (with a "model"
copy and a step counter beside it), every key prefixed by "module." as a DataParallel wrapper
saves them.

    python3 make_torch_checkpoint.py weights.safetensors out.pt
"""
import json
import struct
import sys

import torch


def read_safetensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        if info["dtype"] != "F32":
            raise SystemExit("%s: %s is %s, expected F32" % (path, name, info["dtype"]))
        a, b = info["data_offsets"]
        t = torch.frombuffer(bytearray(data[a:b]), dtype=torch.float32) if b > a else torch.zeros(0)
        out[name] = t.reshape(info["shape"]).clone()
    return out


def main():
    src, dst = sys.argv[1], sys.argv[2]
    state = {"module." + k: v.to(torch.float16) for k, v in read_safetensors(src).items()}
    torch.save({"ema_model": state, "model": dict(state), "step": 1234}, dst)
    print("wrote %s: %d tensors" % (dst, len(state)))


if __name__ == "__main__":
    main()
