"""Checks Cairn's ALOHA/ACT HDF5 export with h5py, reading it the way ACT does.

Usage: check_hdf5.py EXPECT.json

EXPECT.json is written by tests/export_formats.rs from the *inputs* of the export (the source
fixture files, their numpy-computed `*.expected.json`, and the hand-made final labels), never
from the exported files. For every exported episode this script

* loads it with ACT's own dataset code, restated here (`get_norm_stats` over the episodes,
  then `EpisodicDataset.__getitem__` at the first, middle and last step: root attr `sim`,
  `/action` for the episode length, `/observations/qpos` and `qvel` at the start step, one
  image per camera stacked and made channel-first with torch, padded actions, normalisation),
  for every episode that has `/action` and `qvel`;
* compares every exported frame with the source file's frame at the aligned index, decoded
  independently here (raw arrays as they are; padded ALOHA JPEG rows with OpenCV as ACT's
  loader does; variable-length JPEGs with PIL), within JPEG tolerance, plus the burned-in
  frame code and the mean colour computed when the fixtures were made;
* compares every stream dataset with the source dataset's rows at the aligned sample
  indices, exactly, at the source's dtype;
* compares the root attributes, the `/annotations` attributes, `phase` (recomputed here from
  the segments, frame by frame), and the `segments` / `events` tables with the labels.

Exits non-zero with a message naming the file, dataset and index on the first mismatch.
"""

import io
import json
import sys
import warnings

import cv2
import h5py
import numpy as np
from PIL import Image

# ACT's normalisation divides torch tensors by numpy arrays, which NumPy 2 warns about.
warnings.filterwarnings("ignore", category=DeprecationWarning)


def fail(msg):
    raise SystemExit("FAIL: " + msg)


def check(cond, msg):
    if not cond:
        fail(msg)


def text(v):
    return v.decode("utf-8") if isinstance(v, bytes) else str(v)


def frame_code(rgb):
    """The frame index burned into the top band: bit b is the 8x8 block at x = 8b."""
    code = 0
    for b in range(12):
        block = rgb[2:6, 8 * b + 2 : 8 * b + 6, :].astype(np.float64)
        if block.mean() > 127:
            code |= 1 << b
    return code


def source_frame(src, cam, j):
    ds = src[cam["source"]]
    if cam["coding"] == "raw":
        return ds[j]
    if cam["coding"] == "padded_jpeg":
        # ACT / act-plus-plus decode the whole padded row with OpenCV; the array it gives is
        # what ACT trains on (OpenCV's BGR view of bytes that OpenCV wrote from RGB arrays).
        img = cv2.imdecode(ds[j], 1)
        return img if cam["bgr"] else img[..., ::-1]
    raw = bytes(ds[j])
    return np.asarray(Image.open(io.BytesIO(raw)).convert("RGB"))


def act_get_norm_stats(paths):
    """ACT's `utils.get_norm_stats`, restated: every episode's qpos and action, stacked."""
    import torch

    all_qpos_data, all_action_data = [], []
    for dataset_path in paths:
        with h5py.File(dataset_path, "r") as root:
            qpos = root["/observations/qpos"][()]
            _qvel = root["/observations/qvel"][()]
            action = root["/action"][()]
        all_qpos_data.append(torch.from_numpy(qpos))
        all_action_data.append(torch.from_numpy(action))
    all_qpos_data = torch.stack(all_qpos_data)
    all_action_data = torch.stack(all_action_data)
    action_mean = all_action_data.mean(dim=[0, 1], keepdim=True)
    action_std = torch.clip(all_action_data.std(dim=[0, 1], keepdim=True), 1e-2, np.inf)
    qpos_mean = all_qpos_data.mean(dim=[0, 1], keepdim=True)
    qpos_std = torch.clip(all_qpos_data.std(dim=[0, 1], keepdim=True), 1e-2, np.inf)
    return {
        "action_mean": action_mean.numpy().squeeze(),
        "action_std": action_std.numpy().squeeze(),
        "qpos_mean": qpos_mean.numpy().squeeze(),
        "qpos_std": qpos_std.numpy().squeeze(),
    }


def act_getitem(dataset_path, camera_names, norm_stats, start_ts):
    """ACT's `EpisodicDataset.__getitem__`, restated with a fixed start step."""
    import torch

    with h5py.File(dataset_path, "r") as root:
        is_sim = root.attrs["sim"]
        original_action_shape = root["/action"].shape
        episode_len = original_action_shape[0]
        qpos = root["/observations/qpos"][start_ts]
        _qvel = root["/observations/qvel"][start_ts]
        image_dict = dict()
        for cam_name in camera_names:
            image_dict[cam_name] = root[f"/observations/images/{cam_name}"][start_ts]
        if is_sim:
            action = root["/action"][start_ts:]
            action_len = episode_len - start_ts
        else:
            action = root["/action"][max(0, start_ts - 1) :]
            action_len = episode_len - max(0, start_ts - 1)
    padded_action = np.zeros(original_action_shape, dtype=np.float32)
    padded_action[:action_len] = action
    is_pad = np.zeros(episode_len)
    is_pad[action_len:] = 1
    all_cam_images = np.stack([image_dict[c] for c in camera_names], axis=0)
    image_data = torch.from_numpy(all_cam_images)
    qpos_data = torch.from_numpy(qpos).float()
    action_data = torch.from_numpy(padded_action).float()
    is_pad = torch.from_numpy(is_pad).bool()
    image_data = torch.einsum("k h w c -> k c h w", image_data)
    image_data = image_data / 255.0
    action_data = (action_data - norm_stats["action_mean"]) / norm_stats["action_std"]
    qpos_data = (qpos_data - norm_stats["qpos_mean"]) / norm_stats["qpos_std"]
    return image_data, qpos_data, action_data, is_pad


def act_way(episodes):
    """Loads every episode that ACT can train on (it has /action and qvel) with ACT's own
    dataset code: norm stats over all of them, then items at the first, middle and last step.
    ACT stacks episodes and cameras, so each group of equal shapes is loaded together."""
    groups = {}
    for ep in episodes:
        with h5py.File(ep["file"], "r") as root:
            if "/action" not in root or "/observations/qvel" not in root:
                continue
            cams = sorted(ep["cameras"])
            shapes = {root[f"/observations/images/{c}"].shape[1:] for c in cams}
            if len(shapes) != 1:
                continue
            key = (root["/action"].shape, root["/observations/qpos"].shape, tuple(cams), shapes.pop())
        groups.setdefault(key, []).append(ep)
    loaded = 0
    for (action_shape, _, cams, (h, w, _c)), eps in groups.items():
        stats = act_get_norm_stats([e["file"] for e in eps])
        for ep in eps:
            rows = ep["rows"]
            for start_ts in sorted({0, rows // 2, rows - 1}):
                image, qpos, action, is_pad = act_getitem(ep["file"], list(cams), stats, start_ts)
                check(tuple(image.shape) == (len(cams), 3, h, w), f"{ep['file']}: ACT image {tuple(image.shape)}")
                check(float(image.max()) <= 1.0 and float(image.min()) >= 0.0, f"{ep['file']}: ACT image range")
                check(tuple(action.shape) == action_shape, f"{ep['file']}: ACT action {tuple(action.shape)}")
                check(bool(np.isfinite(action.numpy()).all() and np.isfinite(qpos.numpy()).all()), "finite")
                check(int(is_pad.sum()) == max(0, start_ts - (0 if ep["sim"] else 1)), f"{ep['file']}: is_pad")
                loaded += 1
    return loaded


def check_episode(path, exp, ctx):
    src = h5py.File(exp["source_file"], "r")
    with h5py.File(path, "r") as root:
        rows = exp["rows"]
        where = f"{path}"
        cams = exp["cameras"]
        # Root attributes: ALOHA's and the episode's identity.
        check(bool(root.attrs["sim"]) == exp["sim"], f"{where}: sim {root.attrs['sim']} vs {exp['sim']}")
        check(root.attrs["sim"].dtype == np.bool_, f"{where}: sim is {root.attrs['sim'].dtype}, h5py bool expected")
        check(bool(root.attrs.get("compress", False)) is False, f"{where}: compress")
        for k, v in exp["root"].items():
            got = root.attrs[k]
            got = text(got) if isinstance(v, str) else got.item() if hasattr(got, "item") else got
            check(got == v, f"{where}: root attr {k} = {got!r}, expected {v!r}")
        check(
            [text(c) for c in root.attrs["camera_names"]] == sorted(cams), f"{where}: camera_names"
        )
        check(list(root["frame_time_ns"][()]) == exp["frame_time_ns"], f"{where}: frame_time_ns")

        # Cameras: every row equals the source's aligned frame.
        stats = []
        for name, cam in cams.items():
            ds = root[f"/observations/images/{name}"]
            check(ds.dtype == np.uint8, f"{where}: {name} dtype {ds.dtype}")
            check(ds.shape == (rows, cam["height"], cam["width"], 3), f"{where}: {name} shape {ds.shape}")
            check(ds.chunks == (1, cam["height"], cam["width"], 3), f"{where}: {name} chunks {ds.chunks}")
            for k in range(rows):
                j = cam["frames"][k]
                got = ds[k]
                want = source_frame(src, cam, j)
                diff = np.abs(got.astype(np.int16) - want.astype(np.int16))
                mean_abs = float(diff.mean())
                stats.append(mean_abs)
                check(mean_abs <= cam["mean_abs_tolerance"], f"{where}: {name} row {k} (source frame {j}): mean |diff| {mean_abs:.2f}")
                check(frame_code(got) == cam["frame_codes"][j], f"{where}: {name} row {k} shows frame {frame_code(got)}, expected {cam['frame_codes'][j]}")
                means = got.reshape(-1, 3).astype(np.float64).mean(axis=0)
                check(
                    np.all(np.abs(means - np.array(cam["mean_rgb"][j])) < 3.0),
                    f"{where}: {name} row {k} mean colour {means} vs {cam['mean_rgb'][j]} (true RGB expected)",
                )
        # Streams: exact at the source dtype.
        for dpath, s in exp["streams"].items():
            check(dpath in root, f"{where}: {dpath} missing")
            ds = root[dpath]
            sds = src[s["source"]]
            check(ds.dtype == sds.dtype, f"{where}: {dpath} dtype {ds.dtype}, source {sds.dtype}")
            want = sds[()][np.array(s["samples"])]
            want = want.reshape(rows, -1)
            got = ds[()]
            check(got.shape == want.shape, f"{where}: {dpath} shape {got.shape} vs {want.shape}")
            bad = np.argwhere(got != want)
            check(len(bad) == 0, f"{where}: {dpath} differs at {bad[:3].tolist()}")
            check([text(c) for c in ds.attrs["channel_names"]] == s["channel_names"], f"{where}: {dpath} channel_names")
        for dpath in exp["absent"]:
            check(dpath not in root, f"{where}: {dpath} should be absent (no such stream)")

        # Annotations.
        a = root["annotations"]
        rec = exp["record"]
        for k in ("success", "borderline"):
            check(bool(a.attrs[k]) == rec[k], f"{where}: annotations@{k}")
        check(int(a.attrs["score"]) == rec["score"], f"{where}: score")
        for k in ("confidence", "difficulty"):
            check(float(a.attrs[k]) == rec[k], f"{where}: {k}")
        check(text(a.attrs["instruction"]) == rec["instruction"], f"{where}: instruction")
        check(text(a.attrs["failure_cause"]) == (rec["failure_cause"] or ""), f"{where}: failure_cause")
        check(json.loads(text(a.attrs["metadata"])) == rec["metadata"], f"{where}: metadata")
        lab = exp["label"]
        check(text(a.attrs["tier"]) == lab["tier"], f"{where}: tier")
        check([text(x) for x in a.attrs["annotators"]] == lab["annotators"], f"{where}: annotators")
        check([text(x) for x in a.attrs["instructions"]] == lab["instructions"], f"{where}: instructions")
        check(int(a.attrs["annotation_ms"]) == lab["annotation_ms"], f"{where}: annotation_ms")
        check(int(a.attrs["protocol_version"]) == lab["protocol_version"], f"{where}: protocol_version")
        check(float(a.attrs["weight"]) == exp["weight"], f"{where}: weight")
        check(text(a.attrs["batch"]) == exp["batch"], f"{where}: batch")
        check(json.loads(text(a.attrs["agreement"])) == exp["agreement"], f"{where}: agreement")
        names = ctx["phase_names"]
        check([text(x) for x in a.attrs["phase_names"]] == names, f"{where}: phase_names")
        lanes = [(f"phase_{arm}", arm) for arm in ctx["arms"]] or [("phase", None)]
        for dname, arm in lanes:
            want = np.full(rows, -1)
            for seg in rec["segments"]:
                if seg.get("arm") == arm:
                    want[seg["start_frame"] : seg["end_frame"]] = names.index(seg["phase"])
            check([text(x) for x in a[dname].attrs["phase_names"]] == names, f"{where}: {dname}@phase_names")
            got = a[dname][()]
            check(got.shape == (rows,), f"{where}: {dname} shape {got.shape}")
            check(np.issubdtype(got.dtype, np.integer), f"{where}: {dname} dtype {got.dtype}")
            bad = np.flatnonzero(got != want)
            check(len(bad) == 0, f"{where}: {dname} differs from the segments at frames {bad[:5].tolist()}")
        segs = a["segments"][()]
        check(len(segs) == len(rec["segments"]), f"{where}: {len(segs)} segment rows")
        for row, seg in zip(segs, rec["segments"]):
            check(text(row["phase"]) == seg["phase"], f"{where}: segment phase")
            check(int(row["phase_index"]) == names.index(seg["phase"]), f"{where}: segment phase_index")
            check((int(row["start_frame"]), int(row["end_frame"])) == (seg["start_frame"], seg["end_frame"]), f"{where}: segment frames")
            check(text(row["arm"]) == (seg.get("arm") or ""), f"{where}: segment arm")
        evs = a["events"][()]
        check(len(evs) == len(rec["events"]), f"{where}: {len(evs)} event rows")
        for row, ev in zip(evs, rec["events"]):
            check((text(row["type"]), int(row["frame"]), text(row["arm"])) == (ev["type"], ev["frame"], ev.get("arm") or ""), f"{where}: event {ev}")
    src.close()
    return stats


def main():
    exp = json.load(open(sys.argv[1]))
    all_stats = []
    for ep in exp["episodes"]:
        all_stats += check_episode(ep["file"], ep, exp)
    items = act_way(exp["episodes"])
    print(
        f"check_hdf5: {len(exp['episodes'])} episodes, {len(all_stats)} frames OK, "
        f"{items} items through ACT's EpisodicDataset code "
        f"(mean |diff| vs source: mean {np.mean(all_stats):.3f}, max {np.max(all_stats):.3f})"
    )


if __name__ == "__main__":
    main()
