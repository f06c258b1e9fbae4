"""``hypermorl-pgmorl``: the command line of :mod:`hypermorl_ros.analysis.pgmorl`."""

from __future__ import annotations

import argparse
import sys

from hypermorl_ros.core.command_line import (deprecated_option, ends_in_one_line, fail,
                                             module_docstring, number, output_folder,
                                             strip_ros_args)


@ends_in_one_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="hypermorl-pgmorl", description=module_docstring("hypermorl_ros.analysis.pgmorl"),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problem", dest="env", help="problem, e.g. MO-Swimmer-v2 (required)")
    deprecated_option(parser, "--env", "--problem", dest="env")
    parser.add_argument("--total-steps", type=number("[1, inf)", int), required=True,
                        help="env-step budget")
    parser.add_argument("--out", required=True, help="folder for results.json, archive.npz")
    parser.add_argument("--seed", type=number("[0, inf)", int), default=0)
    parser.add_argument("--workers", type=number("[1, inf)", int), default=None,
                        help="evaluation processes")
    args = parser.parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    if not args.env:
        fail("give the problem: --problem ID")

    from hypermorl_ros.analysis.pgmorl import run_pgmorl

    try:
        report = run_pgmorl(args.env, args.total_steps, output_folder(args.out), args.seed,
                            args.workers)
    except (RuntimeError, ValueError) as exc:
        fail(str(exc))
    print(f"{report['env_id']}: PG-MORL archive of {report['num_policies']} policies, HV "
          f"{report['hv']:.6g} after {report['training']['env_steps']:,} env steps in "
          f"{report['training']['wall_time_s']:.0f} s -> {args.out}/results.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
