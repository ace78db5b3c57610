"""The Python side of parsurg's log interop test: PyPI `lcm`'s EventLog reads a log, and the lcm-gen
Python modules (generated at test time into PYDIR) decode, re-encode and compare every event.

    python3 log_read.py FILE PYDIR

Output: one line "OK CHANNEL TYPE" per decoded event, then "decoded N"; exit 1 if any event failed.
"""
import importlib
import pathlib
import struct
import sys

import lcm


def main(path, pydir):
    sys.path.insert(0, pydir)
    by_fingerprint = {}
    for module_file in sorted(pathlib.Path(pydir, "parsurg").glob("*.py")):
        if module_file.stem == "__init__":
            continue
        module = importlib.import_module("parsurg." + module_file.stem)
        cls = getattr(module, module_file.stem)
        by_fingerprint[cls._get_packed_fingerprint()] = cls
    decoded = failed = 0
    for event in lcm.EventLog(path, "r"):
        cls = by_fingerprint.get(event.data[:8])
        if cls is None:
            print("UNKNOWN", event.channel, struct.unpack(">Q", event.data[:8])[0])
            failed += 1
            continue
        message = cls.decode(event.data)
        if message.encode() != event.data:
            print("MISMATCH", event.channel, cls.__name__)
            failed += 1
            continue
        print("OK", event.channel, "parsurg." + cls.__name__)
        decoded += 1
    print("decoded", decoded)
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
