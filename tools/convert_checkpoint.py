#!/usr/bin/env python3
"""Convert the official DAGE PyTorch checkpoint to safetensors for `dage --core dage`.

Needs only torch (no safetensors package): the file is written in the standard safetensors
layout (8-byte little-endian header length, JSON header padded with spaces to a multiple of 8,
raw little-endian tensors in name order). Every tensor is converted to float32. The C++ side
never unpickles; it checks every key and shape against the network config when loading.

    python3 tools/convert_checkpoint.py model.pt model.safetensors

The official checkpoint holds 1825 entries (`ema_model`, `model` or the plain state dict are
all accepted); the script refuses a file with any other count unless --allow-key-count-mismatch.
"""
import argparse
import ctypes
import json
import os
import struct
import sys

import torch

EXPECTED_KEYS = 1825


def load_state_dict(path):
    ckpt = torch.load(path, map_location="cpu")
    for key in ("ema_model", "model", "state_dict"):
        if isinstance(ckpt, dict) and key in ckpt and isinstance(ckpt[key], dict):
            ckpt = ckpt[key]
            break
    state = {k: v for k, v in ckpt.items() if isinstance(v, torch.Tensor)}
    # Checkpoints saved from a DataParallel/compiled wrapper prefix every key.
    for prefix in ("module.", "_orig_mod."):
        if state and all(k.startswith(prefix) for k in state):
            state = {k[len(prefix):]: v for k, v in state.items()}
    return state


def write_safetensors(state, path, metadata):
    header = {"__metadata__": metadata}
    offset = 0
    blobs = []
    for name in sorted(state):
        t = state[name].detach().to(torch.float32).contiguous().cpu()
        # Raw bytes straight from the tensor's memory (x86 is little-endian), so numpy is not needed.
        data = ctypes.string_at(t.data_ptr(), t.numel() * 4) if t.numel() else b""
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
        blobs.append(data)
    text = json.dumps(header, separators=(",", ":"))
    text += " " * ((8 - len(text) % 8) % 8)
    tmp = path + ".tmp-%d" % os.getpid()
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text.encode("utf-8"))
        for b in blobs:
            f.write(b)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="official .pt/.pth checkpoint")
    ap.add_argument("output", help="output .safetensors")
    ap.add_argument("--allow-key-count-mismatch", action="store_true")
    a = ap.parse_args()
    state = load_state_dict(a.checkpoint)
    if len(state) != EXPECTED_KEYS and not a.allow_key_count_mismatch:
        sys.exit("%s: holds %d tensors, the official DAGE checkpoint has %d; pass --allow-key-count-mismatch to convert anyway"
                 % (a.checkpoint, len(state), EXPECTED_KEYS))
    bad = [k for k, v in state.items() if not torch.isfinite(v.float()).all()]
    if bad:
        sys.exit("%s: tensor %s holds NaN/inf; the checkpoint is corrupt" % (a.checkpoint, bad[0]))
    write_safetensors(state, a.output, {"format": "pt", "source": os.path.basename(a.checkpoint), "keys": str(len(state))})
    print("wrote %s: %d tensors" % (a.output, len(state)))


if sys.byteorder != "little":
    sys.exit("convert_checkpoint.py writes little-endian data and must run on a little-endian machine")

if __name__ == "__main__":
    main()
