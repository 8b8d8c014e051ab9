#!/usr/bin/env python3
"""Every `rosrun modex modex ...` command line in the README, docs/*.md and scripts/*.sh is
accepted by the tool's option check (an option its subcommand does not list is refused:
a documented command that the tool refuses is a broken instruction).

  python3 scripts/check_documented_commands.py /path/to/modex [repo root]

All command lines go to the tool in one process (MODEX_CHECK_OPTIONS_OF=<file>: the tool checks
the options of each line and exits). Only the options' names are checked, by design: the docs
write values such as N or FILE, so each line is sent as its words and its option names, each
option with the value "x".
Prints each refused one with its file and line; exits 1 if any was refused."""
import glob
import os
import re
import subprocess
import sys
import tempfile

STOP = {"&&", "||", ";", "|", ">", ">>", "2>&1", "&"}


def command_lines(path):
    """(line number, [words], [option names]) for each `rosrun modex modex` in the file."""
    logical = []  # (first line number, the line with its backslash continuations joined)
    for n, raw in enumerate(open(path, encoding="utf-8").read().split("\n"), 1):
        if logical and logical[-1][1].endswith("\\"):
            logical[-1] = (logical[-1][0], logical[-1][1][:-1] + " " + raw)
        else:
            logical.append((n, raw))
    for lineno, line in logical:
        for m in re.finditer(r"rosrun modex modex\b", line):
            tokens = line[m.end():].split()
            words, options = [], []
            for t in tokens:
                if t in STOP or t.startswith("#") or t.startswith("`") and words:
                    break
                last = t.endswith("`")  # the end of an inline `command`
                t = t.strip("[]()`\"',")
                if not t:
                    if last:
                        break
                    continue
                if t.startswith("--"):
                    name = t[2:].split("=")[0].split("|")[0].rstrip(":")
                    if name and name != "help":
                        options.append(name)
                elif not options and len(words) < 2:
                    words.append(t)
                if last:
                    break
            if words and re.match(r"[a-z]", words[0]):  # not a script's "$@" or "$c"
                yield lineno, words, options


def main():
    tool = sys.argv[1]
    root = sys.argv[2] if len(sys.argv) > 2 else os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    files = [p for p in [os.path.join(root, "README.md")] if os.path.exists(p)] + sorted(glob.glob(os.path.join(root, "docs", "*.md"))) + \
        sorted(glob.glob(os.path.join(root, "scripts", "*.sh")))
    found = []  # (file, line, words, the command line's arguments)
    for path in files:
        for lineno, words, options in command_lines(path):
            argv = list(words)
            for o in dict.fromkeys(options):
                argv += ["--" + o, "x"]
            found.append((os.path.relpath(path, root), lineno, words, argv))
    with tempfile.NamedTemporaryFile("w", suffix=".txt") as f:
        f.write("".join("\t".join(argv) + "\n" for _, _, _, argv in found))
        f.flush()
        r = subprocess.run([tool], env=dict(os.environ, MODEX_CHECK_OPTIONS_OF=f.name), capture_output=True, text=True)
    refused = 0
    for line in r.stdout.splitlines():
        m = re.match(r"line (\d+) refused: (.*)", line)
        if m:
            refused += 1
            path, lineno, words, _ = found[int(m.group(1)) - 1]
            print("%s:%d: modex %s: %s" % (path, lineno, " ".join(words), m.group(2)[:400]))
    if r.returncode not in (0, 1) or (r.returncode == 1) != (refused > 0):
        print("the tool failed: rc %d, %s" % (r.returncode, (r.stderr or r.stdout).strip()[-400:]))
        sys.exit(1)
    print("%d documented command lines checked, %d refused" % (len(found), refused))
    sys.exit(1 if refused or not found else 0)


if __name__ == "__main__":
    main()
