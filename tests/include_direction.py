#!/usr/bin/env python3
"""Each library includes only libraries below it (docs/architecture.md, "Layers").

    include_direction.py SOURCE_DIR   check every #include "consensus/..." of the tree
    include_direction.py --self-test  plant bad includes in a temporary tree; they must be found

For every #include "consensus/..." (or <consensus/...>) in a C/C++ file of a layer folder, the
folder that owns the header (the X of X/include/consensus/...) is looked up, and the include
fails, named by file:line, unless the owner is the file's own folder or a layer below it. A
header no folder owns fails too (a stale path). Folders of one layer are peers: neither
includes the other. The table below is the one of docs/architecture.md, which must name the
same folders.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

# Bottom up: (layer, folders). A folder may include its own headers and those of lower layers.
LAYERS = [
    ("base", ["base/exit_code", "base/realtime", "base/net"]),
    ("errors", ["base/error"]),
    ("robot", ["plant"]),
    ("wire and DDS", ["idl"]),
    ("method core", ["agent/method"]),
    ("scenario", ["agent/scenario"]),
    ("run", ["agent/run"]),
    ("session", ["agent/session"]),
    ("agent process", ["agent/process"]),
    ("launch, bottom", ["launch/recording", "launch/security", "launch/robot", "launch/clock"]),
    ("launch, middle", ["launch/live", "launch/sim"]),
    ("launch, top", ["launch/sweep", "launch/launcher"]),
    ("tools and tests", ["tools", "tests", "bench"]),
]
SOURCE_SUFFIXES = (".cpp", ".hpp", ".h", ".c", ".cc", ".hh", ".cpp.in", ".hpp.in")
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"](consensus/[^">]+)[">]')
SKIP_DIRS = {"build", ".git", "node_modules", "results"}


def rank_of(path):
    """(rank, folder) of the longest layer folder that contains `path`, or None."""
    best = None
    for rank, (_, folders) in enumerate(LAYERS):
        for folder in folders:
            if path == folder or path.startswith(folder + "/"):
                if best is None or len(folder) > len(best[1]):
                    best = (rank, folder)
    return best


def source_files(root):
    for top in sorted({f.split("/")[0] for _, fs in LAYERS for f in fs}):
        for dirpath, dirnames, filenames in os.walk(os.path.join(root, top)):
            dirnames[:] = sorted(d for d in dirnames if d not in SKIP_DIRS)
            for name in sorted(filenames):
                if name.endswith(SOURCE_SUFFIXES):
                    yield os.path.relpath(os.path.join(dirpath, name), root)


def header_owners(root, files):
    """'consensus/x/y.hpp' -> the folder whose include/ holds it."""
    owners = {}
    for path in files:
        parts = path.split("/")
        if "include" in parts:
            i = parts.index("include")
            if i + 1 < len(parts) and parts[i + 1] == "consensus":
                owners.setdefault("/".join(parts[i + 1:]), []).append("/".join(parts[:i]))
    return owners


def check(root):
    files = list(source_files(root))
    owners = header_owners(root, files)
    problems = []
    for header, folders in sorted(owners.items()):
        if len(folders) > 1:
            problems.append(f"{header}: owned by several folders: {', '.join(folders)}")
    checked = 0
    for path in files:
        mine = rank_of(path)
        if mine is None:
            continue
        with open(os.path.join(root, path), encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                checked += 1
                header = m.group(1)
                where = f"{path}:{number}: #include \"{header}\""
                if header not in owners:
                    problems.append(f"{where}: no folder owns this header (no */include/{header})")
                    continue
                owner = owners[header][0]
                theirs = rank_of(owner)
                if theirs is None:
                    problems.append(f"{where}: its folder {owner}/ is in no layer")
                elif theirs[1] == mine[1]:
                    continue
                elif theirs[0] == mine[0]:
                    problems.append(f"{where}: {theirs[1]}/ is a peer of {mine[1]}/ "
                                    f"(layer '{LAYERS[mine[0]][0]}'); peers do not include "
                                    f"each other")
                elif theirs[0] > mine[0]:
                    problems.append(f"{where}: {theirs[1]}/ (layer '{LAYERS[theirs[0]][0]}') is "
                                    f"above {mine[1]}/ (layer '{LAYERS[mine[0]][0]}')")
    return problems, checked


def check_doc(root):
    """The layer table of docs/architecture.md names exactly the folders of LAYERS."""
    path = os.path.join(root, "docs", "architecture.md")
    text = open(path, encoding="utf-8").read()
    start = text.find("## Layers")
    end = text.find("\n## ", start + 1)
    if start < 0:
        return [f"docs/architecture.md: no '## Layers' section"]
    table = [l for l in text[start:end].splitlines() if l.startswith("|")]
    named = set()
    for row in table[2:]:
        cells = row.split("|")
        if len(cells) > 2:
            named.update(f.rstrip("/") for f in re.findall(r"`([a-z_/]+/)`", cells[2]))
    mine = {f for _, fs in LAYERS for f in fs}
    problems = []
    for f in sorted(mine - named):
        problems.append(f"docs/architecture.md: the layer table does not name {f}/")
    for f in sorted(n for n in named - mine if rank_of(n) is None):
        problems.append(f"docs/architecture.md: the layer table names {f}/, which "
                        f"tests/include_direction.py does not know")
    return problems


def self_test():
    """A temporary tree with good and planted bad includes: every bad one must be named."""
    work = tempfile.mkdtemp(prefix="include_direction.")
    try:
        def put(path, text):
            full = os.path.join(work, path)
            os.makedirs(os.path.dirname(full), exist_ok=True)
            with open(full, "w") as f:
                f.write(text)

        put("base/exit_code/include/consensus/exit_code/exit_code.hpp", "#pragma once\n")
        put("base/realtime/include/consensus/realtime/realtime.hpp", "#pragma once\n")
        put("plant/include/consensus/plant/arm.hpp",
            '#pragma once\n#include "consensus/exit_code/exit_code.hpp"\n')
        put("agent/method/include/consensus/method/agent.hpp",
            '#pragma once\n#include "consensus/plant/arm.hpp"\n')
        put("agent/run/include/consensus/run/window.hpp",
            '#pragma once\n#include "consensus/method/agent.hpp"\n')
        put("launch/sim/include/consensus/sim/simulator.hpp",
            '#pragma once\n#include "consensus/run/window.hpp"\n')
        put("launch/sweep/src/runner.cpp", '#include "consensus/sim/simulator.hpp"\n')
        put("tests/test_sim.cpp", '#include <consensus/sim/simulator.hpp>\n')
        good, _ = check(work)
        if good:
            print("self-test: a tree of good includes was refused:\n  " + "\n  ".join(good))
            return 1
        planted = {
            "plant/src/arm.cpp": '// plant uses the agent\n#include "consensus/method/agent.hpp"\n',
            "agent/run/src/window.cpp": '#include "consensus/run/window.hpp"\n'
                                        '#include <consensus/sim/simulator.hpp>\n',
            "base/realtime/src/realtime.cpp": '#include "consensus/plant/arm.hpp"\n',
            "base/exit_code/src/x.cpp": '#include "consensus/realtime/realtime.hpp"\n',
            "agent/method/src/agent.cpp": '#include "consensus/scenario.hpp"\n',
        }
        for path, text in planted.items():
            put(path, text)
        expected = ["plant/src/arm.cpp:2:", "agent/run/src/window.cpp:2:",
                    "base/realtime/src/realtime.cpp:1:", "base/exit_code/src/x.cpp:1:",
                    "agent/method/src/agent.cpp:1:"]
        out = subprocess.run([sys.executable, os.path.abspath(__file__), work, "--no-doc"],
                             capture_output=True, text=True)
        missing = [e for e in expected if e not in out.stdout]
        extra = [l for l in out.stdout.splitlines()
                 if l.startswith("  ") and not any(e in l for e in expected)]
        if out.returncode != 1 or missing or extra:
            print(f"self-test: the check exited {out.returncode}, missed {missing}, "
                  f"also named {extra}:\n{out.stdout}{out.stderr}")
            return 1
        print("self-test: the planted includes were named:\n" + out.stdout)
        return 0
    finally:
        shutil.rmtree(work)


def main(argv):
    if argv[1:] == ["--self-test"]:
        return self_test()
    if len(argv) not in (2, 3) or (len(argv) == 3 and argv[2] != "--no-doc"):
        print(__doc__)
        return 2
    root = argv[1]
    problems, checked = check(root)
    if len(argv) == 2:
        problems += check_doc(root)
    if problems:
        print(f"include direction: {len(problems)} problem(s) in {root}:")
        for p in problems:
            print("  " + p)
        return 1
    print(f"include direction: {checked} project includes, each from its own folder or below")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
