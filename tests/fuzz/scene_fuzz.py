"""caging-sim on mutated scene files: whatever a file says, the run ends within its bound with an exit code that
means what docs/running.md says (0 success, 1 failure, 2 refused input, 3 a numerical fault named in the summary),
and what it writes is valid: summary.json strict JSON in UTF-8, no partial file left.

    scene_fuzz.py CAGING_SIM SCENE WORK_DIR [FILES [SEED]]

Seeded: the same seed mutates the same way. Each file is the scene with one to three mutations: a number replaced
by an extreme or a slight change, a line deleted or repeated, a name given control characters or bytes that are
not UTF-8, bytes flipped.
"""
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time

SIM, SCENE, WORK = sys.argv[1:4]
FILES = int(sys.argv[4]) if len(sys.argv) > 4 else 300
SEED = int(sys.argv[5]) if len(sys.argv) > 5 else 30
RUN_BOUND_S = 30  # the longest a run may take: the longest scene the limits let through, on this machine, is ~10 s
NUMBER = re.compile(rb"(?<![A-Za-z_])-?\d+(\.\d+)?([eE][-+]?\d+)?")
EXTREMES = [b"0", b"-0", b"-1", b"1e308", b"-1e308", b"1e-308", b"1e-300", b"4.9e-324", b"nan", b"inf", b"-inf",
            b"9223372036854775807", b"18446744073709551616", b"1e154", b"0.0001", b"1e6", b"3", b"64", b"65"]


def mutate(text, rng):
    kind = rng.randrange(6)
    lines = text.split(b"\n")
    if kind == 0 or kind == 1:  # a number: an extreme, or scaled a little
        spans = [m.span() for m in NUMBER.finditer(text)]
        a, b = rng.choice(spans)
        if kind == 0:
            new = rng.choice(EXTREMES)
        else:
            try:
                new = repr(float(text[a:b]) * rng.choice([0.5, 0.9, 1.1, 2.0, -1.0, 10.0])).encode()
            except ValueError:
                new = b"1"
        return text[:a] + new + text[b:]
    if kind == 2:  # a line deleted
        del lines[rng.randrange(len(lines))]
        return b"\n".join(lines)
    if kind == 3:  # a line repeated
        k = rng.randrange(len(lines))
        lines.insert(k, lines[k])
        return b"\n".join(lines)
    if kind == 4:  # a name: control characters, bytes that are not UTF-8, quotes
        junk = rng.choice([b"tab\\there", b"bad\\377", b"\\001\\002", b"\\\"quote\\\"", b"\xc3\xa9t\xc3\xa9",
                           b"\\n", b"\xff\xfe"])
        return re.sub(rb'name: "[^"]*"', b'name: "' + junk + b'"', text, count=1)
    data = bytearray(text)  # bytes flipped
    for _ in range(rng.randrange(1, 4)):
        data[rng.randrange(len(data))] = rng.randrange(256)
    return bytes(data)


def check(path, out, report):
    start = time.monotonic()
    try:
        run = subprocess.run([SIM, "--config", path, "--out", out, "--quiet"], capture_output=True,
                             timeout=RUN_BOUND_S)
    except subprocess.TimeoutExpired:
        return f"{path}: still running after {RUN_BOUND_S} s"
    took = time.monotonic() - start
    report.append((run.returncode, took))
    stderr = run.stderr.decode("utf-8", "replace")
    if run.returncode not in (0, 1, 2, 3):
        return f"{path}: exit code {run.returncode}: {stderr[-300:]}"
    if run.returncode == 2:
        if not stderr.startswith("caging-sim: "):
            return f"{path}: refused without saying why: {stderr[-300:]}"
        if os.path.exists(os.path.join(out, "summary.json")):
            return f"{path}: refused, but wrote a summary"
        return None
    summary_path = os.path.join(out, "summary.json")
    if not os.path.exists(summary_path):
        return f"{path}: exit {run.returncode} and no summary.json: {stderr[-300:]}"
    with open(summary_path, "rb") as f:
        raw = f.read()
    try:
        summary = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        return f"{path}: summary.json is not valid JSON in UTF-8 ({e})"
    if run.returncode == 3 and not any(x.startswith("numerical fault: ") for x in summary["failures"]):
        return f"{path}: exit 3 without a numerical fault named: {summary['failures']}"
    if run.returncode in (0, 1) and summary["success"] != (run.returncode == 0):
        return f"{path}: exit {run.returncode} and success {summary['success']}"
    leftovers = [n for n in os.listdir(out) if n.endswith(".partial")]
    if leftovers:
        return f"{path}: left {leftovers}"
    return None


def main():
    with open(SCENE, "rb") as f:
        scene = f.read()
    rng = random.Random(SEED)
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    problems, report = [], []
    for k in range(FILES):
        text = scene
        for _ in range(rng.randrange(1, 4)):
            text = mutate(text, rng)
        path = os.path.join(WORK, f"scene_{k:03d}.textproto")
        with open(path, "wb") as f:
            f.write(text)
        problem = check(path, os.path.join(WORK, f"out_{k:03d}"), report)
        if problem:
            problems.append(problem)
        shutil.rmtree(os.path.join(WORK, f"out_{k:03d}"), ignore_errors=True)
    codes = {c: sum(1 for r, _ in report if r == c) for c in sorted({r for r, _ in report})}
    print(f"{len(report)} mutated scenes, seed {SEED}: exit codes {codes}, longest run "
          f"{max(t for _, t in report):.2f} s")
    for p in problems:
        print("PROBLEM:", p)
    # Enough of them ran a mission, not only the loader's refusals.
    if codes.get(0, 0) + codes.get(1, 0) < FILES // 10:
        print(f"PROBLEM: only {codes.get(0, 0) + codes.get(1, 0)} of {FILES} mutated scenes ran a mission")
        problems.append("too few missions")
    print(f"{len(report) - len(problems)} passed, {len(problems)} failed")
    shutil.rmtree(WORK, ignore_errors=True)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
