#!/usr/bin/env python3
"""Check that a native proprio Parquet file opens in pandas: python3 check_parquet.py FILE N_ROWS.

Used by proprio-data's tests so that "pandas can read our files" stays true. Exits 0 when the
file has N_ROWS rows, the columns episode, label and step, and valid `proprio` metadata; exits 1
with a message otherwise; exits 3 when pandas or pyarrow is not installed (so the caller can
tell a missing tool from a bad file).
"""
import json
import sys

try:
    import pandas as pd
    import pyarrow.parquet as pq
except ImportError as e:  # reported distinctly: the environment, not the file, is at fault
    print(f"check_parquet: cannot import pandas/pyarrow: {e}", file=sys.stderr)
    sys.exit(3)


def fail(msg):
    print(f"check_parquet: {msg}", file=sys.stderr)
    sys.exit(1)


def main():
    if len(sys.argv) != 3:
        fail("usage: check_parquet.py FILE N_ROWS")
    path, want = sys.argv[1], int(sys.argv[2])
    df = pd.read_parquet(path)
    if len(df) != want:
        fail(f"{path}: {len(df)} rows, expected {want}")
    for col in ("episode", "label", "step"):
        if col not in df.columns:
            fail(f"{path}: no column {col!r} (columns: {list(df.columns)})")
    kv = pq.read_metadata(path).metadata or {}
    raw = kv.get(b"proprio")
    if raw is None:
        fail(f"{path}: no 'proprio' key in the file metadata")
    meta = json.loads(raw)
    for key in ("format_version", "classes", "channels", "meta"):
        if key not in meta:
            fail(f"{path}: 'proprio' metadata lacks {key!r}")
    for ch in meta["channels"]:
        if ch["name"] not in df.columns:
            fail(f"{path}: channel {ch['name']!r} has no column")
        if str(df[ch["name"]].dtype) != "float64":
            fail(f"{path}: channel {ch['name']!r} is {df[ch['name']].dtype}, expected float64")
    for key in meta["meta"]:
        if key not in df.columns:
            fail(f"{path}: metadata key {key!r} has no column")
    print(f"check_parquet: {path}: ok ({len(df)} rows, {df['episode'].nunique()} episodes)")


if __name__ == "__main__":
    main()
