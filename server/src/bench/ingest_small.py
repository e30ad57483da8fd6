"""The Python reference of `cairn bench ingest-small` (server/src/bench/small.rs).

What a Python pipeline does with a folder of ALOHA files to get what Cairn's ingest gets:
every dataset read with h5py, every JPEG frame decoded with OpenCV and thumbnailed (160
pixels wide, INTER_AREA, JPEG quality 75), and the outputs written to disk per episode: the
source JPEGs back to back with their offsets (a frame pack), the thumbnails likewise, and the
joint streams as .npy. Files are spread over THREADS threads (OpenCV releases the GIL while
it decodes and encodes; h5py holds its own lock while it reads). Nothing is fsynced.

usage: python ingest_small.py INPUT_DIR OUTPUT_DIR THREADS
prints: {"files": F, "frames": N, "secs": S, "cpu_secs": C}
"""

import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import cv2
import h5py
import numpy as np

THUMB_WIDTH = 160
STREAMS = ["observations/qpos", "observations/qvel", "observations/effort", "action"]


def write_pack(path, frames):
    """Frames back to back in PATH.jpg, their offsets as little-endian u64 in PATH.idx."""
    offsets = np.zeros(len(frames) + 1, dtype="<u8")
    with open(path + ".jpg", "wb") as f:
        for k, data in enumerate(frames):
            f.write(data)
            offsets[k + 1] = offsets[k] + len(data)
    offsets.tofile(path + ".idx")


def ingest(path, out_dir):
    """One episode file into OUT_DIR/<name>/: streams, frame packs, thumbnails. Frames read."""
    name = os.path.splitext(os.path.basename(path))[0]
    dest = os.path.join(out_dir, name)
    os.makedirs(dest, exist_ok=True)
    frames = 0
    with h5py.File(path, "r") as f:
        for i, key in enumerate(STREAMS):
            if key in f:
                np.save(os.path.join(dest, f"stream{i}.npy"), f[key][()])
        images = f["observations/images"]
        for c, cam in enumerate(sorted(images.keys())):
            rows = images[cam][()]
            packed, thumbs = [], []
            for row in rows:
                end = len(row) - int(np.argmax(row[::-1] != 0))
                jpeg = row[:end]
                img = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
                if img is None:
                    raise ValueError(f"{path}: {cam}: a frame does not decode")
                h, w = img.shape[:2]
                tw = min(THUMB_WIDTH, w)
                small = cv2.resize(img, (tw, max(1, h * tw // w)), interpolation=cv2.INTER_AREA)
                ok, thumb = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 75])
                if not ok:
                    raise ValueError(f"{path}: {cam}: thumbnail encoding failed")
                packed.append(jpeg.tobytes())
                thumbs.append(thumb.tobytes())
            write_pack(os.path.join(dest, f"cam{c}"), packed)
            write_pack(os.path.join(dest, f"cam{c}.thumb"), thumbs)
            frames += len(packed)
    return frames


def main():
    src, out_dir, threads = sys.argv[1], sys.argv[2], int(sys.argv[3])
    # One thread per task, as the pool says: OpenCV's own threads would make it more than two.
    cv2.setNumThreads(1)
    files = sorted(os.path.join(src, n) for n in os.listdir(src) if n.endswith((".hdf5", ".h5")))
    cpu0, t = time.process_time(), time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        frames = sum(pool.map(lambda p: ingest(p, out_dir), files))
    secs = time.perf_counter() - t
    print(json.dumps({"files": len(files), "frames": frames, "secs": secs, "cpu_secs": time.process_time() - cpu0}))


if __name__ == "__main__":
    main()
