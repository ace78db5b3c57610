"""The Python side of the golden interop tests (tests/bus_golden.rs): lcm-gen 1.3.1's Python classes.

usage: roundtrip.py PY_PATH TYPES_FILE IN_DIR OUT_DIR AUTHORED_DIR

For every LCM type name in TYPES_FILE (one a line) it prints lcm-gen's fingerprint; decodes
IN_DIR/<type>.bin, encodes it again into OUT_DIR/<type>.bin; and writes a message of its own into
AUTHORED_DIR/<type>.bin: the decoded one with every float, string and boolean changed (integers are
kept, since some are array lengths).
"""
import importlib
import json
import os
import struct
import sys


def load(type_name):
    module = importlib.import_module(type_name)
    return getattr(module, type_name.rsplit(".", 1)[1])


def is_lcm(value):
    return hasattr(value, "_encode_one") and hasattr(value, "__slots__")


def materialize(value):
    """lcm-gen 1.3.1 decodes boolean arrays with map(): a list in Python 2, for which it was written,
    an iterator in Python 3, which its encoder then cannot slice. Turn those back into lists."""
    if isinstance(value, map):
        return list(value)
    if isinstance(value, list):
        return [materialize(v) for v in value]
    if is_lcm(value):
        for slot in value.__slots__:
            setattr(value, slot, materialize(getattr(value, slot)))
    return value


def mutate(value):
    if isinstance(value, bool):
        return not value
    if isinstance(value, float):
        return value * 2.0 + 1.0
    if isinstance(value, str):
        return value + " py"
    if isinstance(value, (list, tuple)):
        return [mutate(v) for v in value]
    if is_lcm(value):
        for slot in value.__slots__:
            setattr(value, slot, mutate(getattr(value, slot)))
        return value
    return value  # int, bytes


def main():
    py_path, types_file, in_dir, out_dir, authored_dir = sys.argv[1:]
    sys.path.insert(0, py_path)
    with open(types_file) as f:
        names = [line.strip() for line in f if line.strip()]
    for name in names:
        cls = load(name)
        (fingerprint,) = struct.unpack(">Q", cls._get_packed_fingerprint())
        report = {"type": name, "fingerprint": "%016x" % fingerprint}
        path = os.path.join(in_dir, name + ".bin")
        if os.path.exists(path):
            try:
                with open(path, "rb") as f:
                    msg = materialize(cls.decode(f.read()))
                with open(os.path.join(out_dir, name + ".bin"), "wb") as f:
                    f.write(msg.encode())
                with open(os.path.join(authored_dir, name + ".bin"), "wb") as f:
                    f.write(mutate(msg).encode())
                report["ok"] = True
            except Exception as e:  # reported to the Rust test, which fails with it
                report["error"] = "%s: %s" % (type(e).__name__, e)
        print(json.dumps(report))


if __name__ == "__main__":
    main()
