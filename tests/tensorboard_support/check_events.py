"""Reads a run directory's event files with TensorBoard's own EventAccumulator and compares
every scalar (tag, step, value) with the run's JSON lines, at f32 precision.

Usage: check_events.py RUN_DIR TAGS_JSON. TAGS_JSON maps each TensorBoard tag to
[jsonl file name, key]. Prints the tags with their point counts; exits non-zero on the
first difference. Exit code 3: TensorBoard is not installed.
"""

import json
import math
import struct
import sys
from pathlib import Path

try:
    from tensorboard.backend.event_processing import event_accumulator
    import tensorboard
except ImportError as e:  # the caller reports the skip
    print(f"tensorboard is not importable: {e}")
    sys.exit(3)


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def main():
    run, tags_path = Path(sys.argv[1]), Path(sys.argv[2])
    tags = json.loads(tags_path.read_text())
    acc = event_accumulator.EventAccumulator(
        str(run), size_guidance={event_accumulator.SCALARS: 0}
    )
    acc.Reload()
    found = set(acc.Tags()["scalars"])
    lines = {}
    expected = {}
    for tag, (file, key) in tags.items():
        if file not in lines:
            text = (run / file).read_text()
            lines[file] = [json.loads(l) for l in text.splitlines()]
        points = [
            (line["env_steps"], f32(line[key]))
            for line in lines[file]
            if line.get(key) is not None
        ]
        if points:
            expected[tag] = points
    errors = []
    if found != set(expected):
        errors.append(
            f"tags differ: only in the event files {sorted(found - set(expected))}, "
            f"only in the JSON lines {sorted(set(expected) - found)}"
        )
    for tag in sorted(found & set(expected)):
        events = acc.Scalars(tag)
        got = [(e.step, e.value) for e in events]
        steps = [s for s, _ in got]
        if any(b <= a for a, b in zip(steps, steps[1:])):
            errors.append(f"{tag}: steps not strictly increasing: {steps}")
        if got != expected[tag]:
            diff = [(g, x) for g, x in zip(got, expected[tag]) if g != x]
            errors.append(
                f"{tag}: {len(got)} events, {len(expected[tag])} JSON values; "
                f"first differences (event, json): {diff[:3]}"
            )
        if any(not math.isfinite(e.wall_time) or e.wall_time <= 0 for e in events):
            errors.append(f"{tag}: wall times not positive")
        print(f"{tag}: {len(got)} points, steps {steps[0]}..{steps[-1]}")
    print(f"tensorboard {tensorboard.__version__}: {len(found)} tags")
    if errors:
        print("\n".join(errors))
        sys.exit(1)


main()
