"""The ``mr-cosim`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import build as fmu_build


def _positive_stories(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--stories {text!r}: must be an integer") from None
    try:
        return fmu_build._check_stories(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cmd_build(args) -> int:
    out = Path(args.out)
    models = fmu_build.available_models()
    print(f"building {', '.join(models)} ({args.stories} stories) into {out}/")
    for name in models:
        path = fmu_build.build_fmu(name, out, args.stories)
        print(f"  {path}")
    return 0


def cmd_validate(args) -> int:
    folder = Path(args.dir)
    if not folder.is_dir():
        print(f"mr-cosim validate: {folder}: no such folder (build the FMUs first: mr-cosim build)",
              file=sys.stderr)
        return 2
    paths = sorted(folder.glob("*.fmu"))
    if not paths:
        print(f"mr-cosim validate: {folder}: no .fmu files (build them first: mr-cosim build)", file=sys.stderr)
        return 2
    failed = 0
    for path, problems in fmu_build.validate(paths).items():
        if problems:
            failed += 1
            print(f"{path}: {len(problems)} problem(s)")
            for problem in problems:
                print(f"  - {problem}")
        else:
            print(f"{path}: valid (fmpy validate: 0 problems)")
    return 1 if failed else 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mr-cosim",
        description="Adaptive semi-active MR-damper control as FMI 2.0 co-simulation FMUs.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs (MRDamper, MRController, ShearFrame)")
    p.add_argument("--out", default=str(fmu_build.DEFAULT_OUT_DIR), help="output folder (default: %(default)s)")
    p.add_argument("--stories", type=_positive_stories, default=3,
                   help="number of stories of the structure and the controller (default: %(default)s)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("validate", help="validate every .fmu in a folder with fmpy; non-zero exit on any problem")
    p.add_argument("dir", nargs="?", default=str(fmu_build.DEFAULT_OUT_DIR),
                   help="folder with the FMUs (default: %(default)s)")
    p.set_defaults(func=cmd_validate)
    return parser


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:
        print(f"mr-cosim {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
