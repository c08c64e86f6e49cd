#!/bin/sh
# The project's virtual environment, .venv in the current folder: the first step of the README's
# quick start. A distribution's own python3 (Debian 12, Ubuntu 24.04) refuses "pip install"
# outside a virtual environment (PEP 668), and Debian and Ubuntu ship the part of venv that
# installs pip (ensurepip) as a package of its own, python3-venv: this script installs it when
# it is missing and it may (root with apt-get), and otherwise says which command to run.
#
# Usage: sh scripts/venv.sh [PYTHON]     (default python3; any Python 3.10 or newer)
set -eu
py="${1:-python3}"
if [ -x .venv/bin/python ] && .venv/bin/python -m pip --version >/dev/null 2>&1; then
    exit 0  # already there
fi
if ! "$py" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null; then
    echo "scripts/venv.sh: $py is not a Python 3.10 or newer (give one: sh scripts/venv.sh python3.11)" >&2
    exit 1
fi
rm -rf .venv
if "$py" -m venv .venv >/dev/null 2>&1; then
    exit 0
fi
rm -rf .venv
if ! "$py" -c 'import ensurepip' >/dev/null 2>&1; then
    pkg="python3-venv"
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        echo "scripts/venv.sh: $py -m venv needs ensurepip: installing the Debian package $pkg"
        apt-get install -y -q "$pkg" >/dev/null 2>&1 \
            || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q "$pkg" >/dev/null; }
        "$py" -m venv .venv
        exit 0
    fi
    echo "scripts/venv.sh: $py -m venv needs ensurepip, which Debian and Ubuntu ship apart:" \
         "run 'sudo apt install $pkg', then this command again" >&2
    exit 1
fi
"$py" -m venv .venv  # fails again: let it say why
