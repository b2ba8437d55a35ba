"""``python -m xgs run …``: the ``xgs run`` command for users who have only the wheel (same
flags, outputs and exit codes: 2 usage, 1 failure, 130 after Ctrl-C)."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from typing import List, Optional

import xgs


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m xgs", description="xgs from the Python wheel")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "run",
        help="the Perceiver over a sequence (as `xgs run`)",
        description="Online RGB-D Gaussian-splatting SLAM over a sequence, as `xgs run`.",
    )
    r.add_argument("seq", nargs="?", help="sequence folder or .mcap file (default: the built-in synthetic scene)")
    r.add_argument("--out", default="xgs-run", metavar="DIR", help="output folder (new or empty unless --force/--resume)")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--force", action="store_true", help="replace an earlier run's outputs in OUT")
    g.add_argument("--resume", action="store_true", help="continue the stopped run in OUT from its checkpoint")
    r.add_argument("--config", metavar="FILE", help="TOML configuration (see `xgs config`)")
    r.add_argument("--mode", choices=["rgbd", "rgb_prior", "rgb"], help="what the sequence supplies for geometry")
    r.add_argument("--quiet", action="store_true", help="no progress output, only the summary")
    r.add_argument("-v", "--verbose", action="store_true", help="one line per frame on stderr")
    r.add_argument("--max-frames", type=int, metavar="N", help="process at most N frames")
    r.add_argument("--stride", type=int, default=1, metavar="K", help="read every K-th frame")
    r.add_argument("--sequential", action="store_true", help="map on the tracking thread")
    r.add_argument("--refine", type=int, metavar="ITERATIONS", help="end-of-run colour refinement iterations")
    r.add_argument("--prior-dir", metavar="DIR", help="read VFM priors from DIR instead of SEQ/prior/")
    r.add_argument("--simulate-prior", action="store_true", help="SIMULATE a VFM prior from sensor depth and ground truth")
    r.add_argument("--prior-scale", type=float, default=1.05, metavar="FACTOR")
    r.add_argument("--prior-noise", type=float, default=0.02, metavar="FRACTION")
    r.add_argument("--downscale", type=int, metavar="FACTOR", help="shrink frames by an integer factor")
    r.add_argument("--compact-ply", action="store_true", help="map.ply with only the map's own SH coefficients")
    r.add_argument("--adapter", metavar="NAME", help="GPU adapter by name substring or #N (default $XGS_ADAPTER)")
    r.add_argument("--semantic-dir", metavar="DIR", help="semantic inputs from DIR instead of SEQ/semantic/")
    r.add_argument("--no-semantics", action="store_true", help="skip semantic distillation")
    return p


def _fmt(v: Optional[float], scale: float, unit: str) -> str:
    return "n/a" if v is None else f"{v * scale:.3f}{unit}"


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()

    def progress(f: dict) -> None:
        if args.verbose:
            print(
                f"frame {f['index']:5}  {f['iterations']:3} iterations"
                f"{'  keyframe' if f['keyframe'] else ''}{'  LOST' if f['lost'] else ''}"
                f"  {f['gaussians']} Gaussians",
                file=sys.stderr,
            )

    if not args.quiet:
        print(f"python -m xgs run: {args.seq or 'synthetic scene'} → {args.out}", file=sys.stderr)
    try:
        m = xgs.run(
            args.seq, args.out, config=args.config, force=args.force, resume=args.resume,
            mode=args.mode, max_frames=args.max_frames, stride=args.stride,
            sequential=args.sequential, refine=args.refine, downscale=args.downscale,
            prior_dir=args.prior_dir, simulate_prior=args.simulate_prior,
            prior_scale=args.prior_scale, prior_noise=args.prior_noise,
            semantic_dir=args.semantic_dir, no_semantics=args.no_semantics,
            compact_ply=args.compact_ply, adapter=args.adapter, progress=progress,
            command_line="python -m xgs " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        )
    except KeyboardInterrupt:
        argv = [a for a in sys.argv[1:] if a != "--force"]
        if "--resume" not in argv:
            argv.append("--resume")
        print(
            f"interrupted: a checkpoint and the outputs so far (metrics.json says \"partial\": "
            f"true) are in {args.out}\ncontinue with:\n  python -m xgs "
            + " ".join(shlex.quote(a) for a in argv),
            file=sys.stderr,
        )
        return 130
    except (ValueError, TypeError, OSError, xgs.XgsError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(
        f"{m['frames']} frames, {m['keyframes']} keyframes, {m['gaussians']} Gaussians, "
        f"{len(m['lost_frames'])} lost; {m['fps']:.2f} FPS; ATE {_fmt(m.get('ate_rmse_m'), 100, ' cm')}; "
        f"PSNR {_fmt(m.get('psnr'), 1, ' dB')}; SSIM {_fmt(m.get('ssim'), 1, '')}"
    )
    print(f"wall time {time.monotonic() - started:.1f} s")
    print(f"outputs in {args.out} (open {args.out}/report.html in a browser)")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "run":
        return run(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
