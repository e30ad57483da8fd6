"""Checks Cairn's CSV export summary with Python's own csv module.

Usage: check_jsonl.py EPISODES.csv EXPECT.json

EXPECT.json is written by tests/export_formats.rs from the exported episodes' inputs:
{"columns": [...], "rows": [[str, ...], ...]}. The CSV must parse with the csv module's
default dialect (RFC 4180 quoting) into exactly that header and those rows, fields that
hold commas, quotes and line breaks included.
"""

import csv
import json
import sys


def main():
    path, expect_path = sys.argv[1], sys.argv[2]
    expect = json.load(open(expect_path, encoding="utf-8"))
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if rows[0] != expect["columns"]:
        raise SystemExit(f"FAIL: {path}: header {rows[0]} != {expect['columns']}")
    body = rows[1:]
    if len(body) != len(expect["rows"]):
        raise SystemExit(f"FAIL: {path}: {len(body)} rows, expected {len(expect['rows'])}")
    for i, (got, want) in enumerate(zip(body, expect["rows"])):
        for col, g, w in zip(expect["columns"], got, want):
            if g != w:
                raise SystemExit(f"FAIL: {path}: row {i} column {col}: {g!r} != {w!r}")
        if len(got) != len(want):
            raise SystemExit(f"FAIL: {path}: row {i} has {len(got)} fields, expected {len(want)}")
    print(f"check_jsonl: {path}: header and {len(body)} rows equal the inputs")


if __name__ == "__main__":
    main()
