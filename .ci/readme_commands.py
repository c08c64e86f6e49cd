"""Print one of the two command lines of the README's "Quick start" code block.

Usage: python3 .ci/readme_commands.py main|test

CI runs exactly what the README tells a new user to run, so the two can never drift apart.
"""
import re
import sys
from pathlib import Path

text = Path(__file__).resolve().parent.parent.joinpath("README.md").read_text(encoding="utf-8")
section = re.search(r"^## Quick start\s*$(.*?)(?=^## )", text, re.M | re.S)
if not section:
    sys.exit("README.md has no '## Quick start' section")
block = re.search(r"```[a-z]*\n(.*?)```", section.group(1), re.S)
if not block:
    sys.exit("README.md 'Quick start' has no code block")
lines = [ln.strip() for ln in block.group(1).splitlines() if ln.strip() and not ln.strip().startswith("#")]
if len(lines) != 2:
    sys.exit(f"README.md 'Quick start' code block must hold exactly two command lines, found {len(lines)}")
print(lines[{"main": 0, "test": 1}[sys.argv[1]]])
