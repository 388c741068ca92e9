"""``python -m rotation_service ape|rpe REF EST``: evo's statistics table, computed by the service.

    python -m rotation_service ape groundtruth.txt estimate.txt --align se3 \\
        --errors translation geodesic --degrees --url http://127.0.0.1:8080 --plot ape.svg

prints, per error, the table ``evo_ape`` prints (its title, then max, mean, median, min, rmse,
sse and std to six decimals); ``--plot`` saves the service's SVG of the first error.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ._client import Client
from ._errors import ProblemError
from ._results import TrajectoryResult

#: The service's error names as evo's pose relations, and their units: (relation, unit).
_EVO_RELATIONS = {
    "translation": ("translation part", "m"),
    "full": ("full transformation", "unit-less"),
    "frobenius": ("rotation part", "unit-less"),
    "phi5": ("rotation part", "unit-less"),
}
_ANGLES = {"geodesic", "phi6", "euler", "phi1", "quaternion_angle", "phi3"}
_ALIGNMENT_LINES = {
    "none": "(not aligned)",
    "se3": "(with SE(3) Umeyama alignment)",
    "sim3": "(with Sim(3) Umeyama alignment)",
    "scale": "(scale corrected)",
    "origin": "(with origin alignment)",
}
_DELTA_UNITS = {"frames": "frames", "meters": "m", "radians": "rad", "degrees": "deg"}


def relation(name: str, degrees: bool) -> tuple[str, str]:
    """evo's name and unit of an error (``geodesic`` is evo's rotation angle)."""
    if name in _EVO_RELATIONS:
        return _EVO_RELATIONS[name]
    if name in ("geodesic", "phi6"):
        return ("rotation angle in degrees", "deg") if degrees else \
            ("rotation angle in radians", "rad")
    if name in _ANGLES:
        return name, "deg" if degrees else "rad"
    return name, "unit-less"


def title(kind: str, name: str, args: argparse.Namespace) -> str:
    """The title evo_ape / evo_rpe print above the statistics."""
    rel, unit = relation(name, args.degrees)
    text = f"{kind.upper()} w.r.t. {rel} ({unit})"
    if kind == "rpe":
        delta = float(args.delta)
        shown = str(int(delta)) if delta.is_integer() and args.delta_unit == "frames" \
            else repr(delta)
        text += f"\nfor delta = {shown} ({_DELTA_UNITS[args.delta_unit]})"
        text += " using all pairs" if args.all_pairs else " using consecutive pairs"
    text += "\n" + _ALIGNMENT_LINES[args.align]
    if args.align in ("se3", "sim3", "scale") and args.n_to_align is not None:
        text = text.replace(_ALIGNMENT_LINES[args.align],
                            f"{_ALIGNMENT_LINES[args.align]} (aligned poses: {args.n_to_align})")
    return text


def table(result: TrajectoryResult, name: str) -> str:
    """evo's ``Result.pretty_str`` statistics: sorted names, right-aligned, six decimals."""
    stats = result.statistics[name]
    return "".join(f"{stat:>10}\t{value:.6f}\n" for stat, value in sorted(stats.items()))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m rotation_service",
                                description="evo's APE/RPE statistics through the service")
    sub = p.add_subparsers(dest="kind", required=True)
    for kind in ("ape", "rpe"):
        s = sub.add_parser(kind, help=f"evo_{kind}'s table")
        s.add_argument("reference", help="reference trajectory file (TUM, KITTI, EuRoC)")
        s.add_argument("estimate", help="estimated trajectory file")
        s.add_argument("--align", choices=list(_ALIGNMENT_LINES), default="none",
                       help="alignment: none (default), se3 (evo -a), sim3 (-as), scale (-s), "
                            "origin (--align_origin)")
        s.add_argument("--errors", nargs="+", default=["translation"],
                       help="pose relations: translation (default), full, geodesic, frobenius, "
                            "or any Huynh metric")
        s.add_argument("--degrees", action="store_true", help="angles in degrees")
        s.add_argument("--n-to-align", type=int, default=None, help="evo's --n_to_align")
        s.add_argument("--max-diff", type=float, default=None, help="association |Δt| (0.01)")
        s.add_argument("--offset", type=float, default=None, help="estimate's clock offset")
        s.add_argument("--format", choices=["tum", "kitti", "euroc"], default=None)
        s.add_argument("--euler-sequence", default=None)
        s.add_argument("--url", default=os.environ.get("ROTSVC_URL", "http://127.0.0.1:8080"),
                       help="the service (default $ROTSVC_URL or http://127.0.0.1:8080)")
        s.add_argument("--api-key", default=os.environ.get("ROTSVC_API_KEY"))
        s.add_argument("--plot", metavar="OUT.svg", default=None,
                       help="save the service's plot of the first error as SVG")
        if kind == "rpe":
            s.add_argument("--delta", type=float, default=1.0)
            s.add_argument("--delta-unit", choices=list(_DELTA_UNITS), default="frames")
            s.add_argument("--all-pairs", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    options: dict[str, object] = {
        "alignment": args.align,
        "errors": list(args.errors),
        "degrees": args.degrees,
        "format": args.format,
        "align_poses": args.n_to_align,
        "euler_sequence": args.euler_sequence,
    }
    assoc = {k: v for k, v in (("max_difference", args.max_diff), ("offset", args.offset))
             if v is not None}
    if assoc:
        options["association"] = assoc
    if args.kind == "rpe":
        options.update(delta=args.delta, delta_unit=args.delta_unit,
                       all_pairs=args.all_pairs or None)
    with Client(args.url, api_key=args.api_key) as client:
        try:
            method = client.ape if args.kind == "ape" else client.rpe
            result = method(args.reference, args.estimate, **options)  # type: ignore[arg-type]
            blocks = [f"{title(args.kind, name, args)}\n\n{table(result, name)}"
                      for name in args.errors]
            sys.stdout.write("\n".join(blocks) + "\n")
            if args.plot:
                plot = client.ape_svg if args.kind == "ape" else client.rpe_svg
                svg = plot(args.reference, args.estimate, **options)
                with open(args.plot, "wb") as f:
                    f.write(svg)
        except ProblemError as e:
            print(f"error: {e}", file=sys.stderr)
            for pointer, message in e.errors:
                print(f"  {pointer}: {message}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
