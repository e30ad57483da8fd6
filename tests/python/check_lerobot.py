"""Checks Cairn's LeRobot v3.0 exports with the real lerobot package (0.4.4).

Usage: check_lerobot.py EXPECT.json

EXPECT.json is a list of datasets, written by tests/export_lerobot.rs from the export's INPUT
(hand-made labels, fixture names): root, mode (video | inline), fps, the fixture file and its
expected.json (computed in numpy when the fixture was made), the vector features and the
fixture datasets they come from, and per episode its frame count, task, per-frame phases and
the metadata columns. Everything read from the export goes through lerobot's own
LeRobotDataset / LeRobotDatasetMetadata, offline; the sources are read with h5py.
"""

import io
import json
import sys

import h5py
import numpy as np
from PIL import Image

from lerobot.datasets.compute_stats import aggregate_stats, get_feature_stats, sample_indices
from lerobot.datasets.lerobot_dataset import LeRobotDataset

FAILURES = []


def fail(ds, msg):
    FAILURES.append(f"{ds}: {msg}")


def close(a, b, rtol, atol):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=atol)


def frame_code(rgb_hwc):
    """The fixture's burned-in frame index: 12 blocks of 8x8 in the top band, white = 1."""
    return sum(1 << b for b in range(12) if rgb_hwc[4, 8 * b + 4].mean() > 127)


def source_frame(h5, cam, k, bgr):
    """Camera `cam`'s frame k in true colours, read from the fixture with h5py."""
    if f"/observations/images/{cam}" in h5:
        d = h5[f"/observations/images/{cam}"]
        if d.ndim == 4:
            return d[k]
        img = np.asarray(Image.open(io.BytesIO(d[k].tobytes())).convert("RGB"))
        return img[..., ::-1] if bgr else img
    g = h5[f"/cameras/{cam}"]
    if "rgb" in g:
        return g["rgb"][k]
    return np.asarray(Image.open(io.BytesIO(g["jpeg"][k].tobytes())).convert("RGB"))


def check_dataset(spec):
    root, mode = spec["root"], spec["mode"]
    name = f"{root.rsplit('/', 1)[-1]}"
    ds = LeRobotDataset("cairn/export", root=root)
    meta = ds.meta
    fx = json.load(open(spec["fixture_expected"]))
    h5 = h5py.File(spec["fixture"], "r")
    eps = spec["episodes"]
    raw = ds.hf_dataset.with_format(None)

    # Shape of the dataset.
    if meta.info["codebase_version"] != "v3.0":
        fail(name, f"codebase_version {meta.info['codebase_version']}")
    if meta.total_episodes != len(eps) or ds.num_episodes != len(eps):
        fail(name, f"{ds.num_episodes} episodes, expected {len(eps)}")
    total = sum(e["frames"] for e in eps)
    if len(ds) != total or meta.total_frames != total:
        fail(name, f"{len(ds)} frames, expected {total}")
    if meta.fps != spec["fps"]:
        fail(name, f"fps {meta.fps}, expected {spec['fps']}")
    if meta.info.get("phase_names") != spec["phase_names"]:
        fail(name, f"phase names {meta.info.get('phase_names')}")
    cams = sorted(fx["cameras"])
    keys = sorted(k for k in meta.camera_keys)
    if keys != [f"observation.images.{c}" for c in cams]:
        fail(name, f"camera keys {keys}")
    want_dtype = "video" if mode == "video" else "image"
    for k in keys:
        if meta.features[k]["dtype"] != want_dtype:
            fail(name, f"{k} is {meta.features[k]['dtype']}")

    # The episode's first recorded sample of any stream or camera (the capture-time origin).
    origin = min([c["timestamps_ns"][0] for c in fx["cameras"].values()] + [s["timestamps_ns"][0] for s in fx["streams"].values()])
    start = 0
    for e, ep in enumerate(eps):
        row = meta.episodes[e]
        n = ep["frames"]
        # Boundaries: the episode's rows, and its video span.
        if (row["dataset_from_index"], row["dataset_to_index"], row["length"]) != (start, start + n, n):
            fail(name, f"episode {e} boundaries {row['dataset_from_index']}..{row['dataset_to_index']}")
        if row["source/start_ns"] != origin:
            fail(name, f"episode {e} source/start_ns {row['source/start_ns']}, expected {origin}")
        if row["tasks"] != [ep["task"]]:
            fail(name, f"episode {e} tasks {row['tasks']}")
        for key, want in ep["meta"].items():
            got = row[key]
            if key in ("annotation/segments", "annotation/events", "batch/agreement"):
                got = json.loads(got)
            if isinstance(want, float):
                ok = abs(got - want) < 1e-12
            else:
                ok = got == want
            if not ok:
                fail(name, f"episode {e} {key} = {got!r}, expected {want!r}")
        frames = [ds[start + k] for k in range(n)]
        for k, item in enumerate(frames):
            if int(item["episode_index"]) != e or int(item["frame_index"]) != k or int(item["index"]) != start + k:
                fail(name, f"row {start + k}: episode {item['episode_index']} frame {item['frame_index']}")
                break
            if abs(float(item["timestamp"]) - k / spec["fps"]) > 1e-4:
                fail(name, f"row {start + k}: timestamp {item['timestamp']}")
                break
            if item["task"] != ep["task"]:
                fail(name, f"row {start + k}: task {item['task']!r}")
                break
            for key, lane in ep["phase"].items():
                if int(item[key]) != lane[k]:
                    fail(name, f"episode {e} frame {k}: {key} = {int(item[key])}, expected {lane[k]}")
                    break
            # lerobot hands floats out as float32 tensors; the stored column is float64.
            t = (fx["cameras"][fx["reference_camera"]]["timestamps_ns"][k] - origin) / 1e9
            stored = raw[start + k]["capture_time"]
            if abs(stored - t) > 1e-12 or abs(float(item["capture_time"]) - t) > 1e-6:
                fail(name, f"episode {e} frame {k}: capture_time {stored}, expected {t}")
                break
        # State, action and the other streams: the aligned source samples, exactly (as
        # stored; lerobot's items are the same values as float32 tensors).
        for key, sources in spec["features"].items():
            dtype = np.dtype(meta.features[key]["dtype"])
            got = np.asarray([raw[start + k][key] for k in range(n)], dtype=dtype)
            items = np.stack([f[key].numpy() for f in frames])
            if not np.array_equal(items, got.astype(items.dtype)):
                fail(name, f"episode {e} {key}: lerobot's items differ from the stored values")
            parts = []
            for path, nearest in sources:
                data = h5[path][()]
                idx = fx["nearest"][nearest] if nearest else list(range(n))
                parts.append(data[idx[:n]].reshape(n, -1))
            want = np.concatenate(parts, axis=1)
            if want.dtype != dtype:
                fail(name, f"{key} is {dtype}, its sources are {want.dtype}")
            if got.shape != want.shape or not np.array_equal(got, want):
                fail(name, f"episode {e} {key}: values differ from the aligned source samples")
        # Cameras: every frame is the source frame (frame code exact, pixels within JPEG
        # tolerance, true colours); inline images are the stored bytes.
        for cam in cams:
            key = f"observation.images.{cam}"
            bgr = mode == "inline" and meta.features[key].get("info", {}).get("image.color_order") == "bgr"
            exp = fx["cameras"][cam]
            for k in range(n):
                img = (frames[k][key].numpy().transpose(1, 2, 0) * 255.0).round().astype(np.uint8)
                if frame_code(img) != exp["frame_codes"][k]:
                    fail(name, f"episode {e} {key} frame {k}: code {frame_code(img)}, expected {exp['frame_codes'][k]}")
                    break
                true = img[..., ::-1] if bgr else img
                mean = true.reshape(-1, 3).mean(axis=0)
                if np.abs(mean - np.array(exp["mean_rgb"][k])).max() > 4.0:
                    fail(name, f"episode {e} {key} frame {k}: mean colour {mean}, expected {exp['mean_rgb'][k]}")
                    break
                src = source_frame(h5, cam, k, fx["format"] == "aloha").astype(np.float64)
                diff = np.abs(true.astype(np.float64) - src).mean()
                if diff > (6.0 if mode == "video" else 3.0):
                    fail(name, f"episode {e} {key} frame {k}: mean abs difference {diff:.2f} from the source frame")
                    break
            if mode == "inline" and exp["jpeg_sha256"] is not None:
                import hashlib
                import pyarrow.parquet as pq

                import glob

                files = sorted(glob.glob(f"{root}/data/*/*.parquet"))
                blobs = [b for f in files for b in pq.read_table(f, columns=[key]).column(key).to_pylist()]
                blobs = blobs[start:start + n]
                shas = [hashlib.sha256(b["bytes"]).hexdigest() for b in blobs]
                if shas != exp["jpeg_sha256"][:n]:
                    fail(name, f"episode {e} {key}: inline bytes are not the stored JPEGs")
        start += n

    # Both of lerobot's video decoders read the videos: torchcodec (its default, with the
    # system FFmpeg libraries) above, PyAV here; they must give the same frames.
    if mode == "video":
        if ds.video_backend != "torchcodec":
            fail(name, f"lerobot chose the {ds.video_backend} decoder, not torchcodec")
        pyav = LeRobotDataset("cairn/export", root=root, video_backend="pyav")
        for i in range(len(pyav)):
            a, b = ds[i], pyav[i]
            for key in keys:
                d = float((a[key] - b[key]).abs().max())
                if d > 3 / 255:
                    fail(name, f"row {i} {key}: torchcodec and PyAV differ by {d * 255:.1f}/255")
                    break

    # Statistics: lerobot's own functions over the exported columns, aggregated its way.
    check_stats(name, ds, meta, spec, h5, fx)


def check_stats(name, ds, meta, spec, h5, fx):
    hf = ds.hf_dataset.with_format(None)
    per_episode = []
    for e in range(meta.total_episodes):
        row = meta.episodes[e]
        a, b = row["dataset_from_index"], row["dataset_to_index"]
        part = hf.select(range(a, b))
        stats = {}
        for key, ft in meta.features.items():
            if ft["dtype"] in ("image", "video"):
                cam = key.rsplit(".", 1)[-1]
                bgr = spec["mode"] == "inline" and ft.get("info", {}).get("image.color_order") == "bgr"
                idx = sample_indices(b - a)
                imgs = [source_frame(h5, cam, k, fx["format"] == "aloha") for k in idx]
                if bgr:
                    imgs = [i[..., ::-1] for i in imgs]
                arr = np.stack([i.transpose(2, 0, 1) for i in imgs]).astype(np.float64)
                s = get_feature_stats(arr, axis=(0, 2, 3), keepdims=True)
                stats[key] = {k: v if k == "count" else np.squeeze(v / 255.0, axis=0) for k, v in s.items()}
            else:
                col = np.asarray(part[key], dtype=np.dtype(ft["dtype"]))
                stats[key] = get_feature_stats(col, axis=0, keepdims=col.ndim == 1)
        per_episode.append(stats)
    want = aggregate_stats(per_episode)
    got = meta.stats
    for key, s in want.items():
        if key not in got:
            fail(name, f"stats.json has no {key}")
            continue
        image = meta.features[key]["dtype"] in ("image", "video")
        for stat, v in s.items():
            g = np.asarray(got[key][stat], dtype=np.float64)
            v = np.asarray(v, dtype=np.float64)
            span = float(np.max(np.asarray(s["max"], dtype=np.float64) - np.asarray(s["min"], dtype=np.float64)))
            # Quantiles come from a 5000-bin histogram whose edges lerobot computes in the
            # feature's dtype; a value on a bin edge may fall one bin over.
            # Image statistics: the reference decodes the fixture's own frames with PIL, the
            # export decoded Cairn's stored JPEGs (re-encoded at ingest for raw cameras), so
            # pixels differ by JPEG noise; quantiles of these few-colour scenes move with it.
            if image:
                atol = 8 / 255 if stat.startswith("q") else 2.5 / 255
            else:
                atol = 2 * span / 5000 + 1e-6 if stat.startswith("q") else 1e-6
            if not close(g, v, rtol=1e-5, atol=atol):
                fail(name, f"stats {key}/{stat}: {g.ravel()[:4]} vs lerobot {v.ravel()[:4]}")


def main():
    specs = json.load(open(sys.argv[1]))
    for spec in specs:
        check_dataset(spec)
        print(f"checked {spec['root']} ({spec['mode']}, {len(spec['episodes'])} episodes)")
    if FAILURES:
        print("\n".join(FAILURES), file=sys.stderr)
        sys.exit(1)
    print(f"{len(specs)} datasets: all checks passed")


if __name__ == "__main__":
    main()
