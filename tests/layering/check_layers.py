#!/usr/bin/env python3
"""The core's folders use only the folders before them, and none of the core uses middleware or generated code.

usage: check_layers.py COMMON_DIR

The order is the one common/CMakeLists.txt explains. A folder may include its own headers and those of any folder
before it; io/ and recording/ sit over the whole core. Exit 0 if every include keeps to that, 1 (naming each file,
line and include) if one does not, 2 on bad input.
"""
import pathlib
import re
import sys

CORE = ["model", "control", "plant", "scene", "decision", "mission"]
OVER_THE_CORE = {"io": CORE + ["io"], "recording": CORE + ["io", "recording"]}
# What the pure core may not include: the DDS middleware, protobuf and the code generated from idl/.
FORBIDDEN_IN_CORE = re.compile(r"fastdds|fastrtps|google/protobuf|\.pb\.h")
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^">]+)[">]')


def allowed_folders(folder):
    if folder in CORE:
        return CORE[: CORE.index(folder) + 1]
    return OVER_THE_CORE.get(folder)


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    root = pathlib.Path(sys.argv[1]) / "caging"
    if not root.is_dir():
        print(f"check_layers.py: {root} is not a directory", file=sys.stderr)
        return 2
    problems = []
    checked = 0
    for path in sorted(root.rglob("*")):
        if path.suffix not in (".h", ".cc"):
            continue
        relative = path.relative_to(root)
        if len(relative.parts) != 2:
            problems.append(f"{path}: outside the folders the layering names")
            continue
        folder = relative.parts[0]
        allowed = allowed_folders(folder)
        if allowed is None:
            problems.append(f"{path}: folder {folder}/ is not in the layering")
            continue
        checked += 1
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            match = INCLUDE.match(line)
            if not match:
                continue
            header = match.group(1)
            if folder in CORE and FORBIDDEN_IN_CORE.search(header):
                problems.append(f"{path}:{number}: the core includes {header}")
            parts = header.split("/")
            if parts[0] == "caging" and len(parts) == 3 and parts[1] not in allowed:
                problems.append(f"{path}:{number}: {folder}/ includes {header}, a folder after it")
    for problem in problems:
        print(problem)
    if checked == 0:
        print(f"check_layers.py: no sources under {root}", file=sys.stderr)
        return 2
    print(f"{checked} files checked, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
