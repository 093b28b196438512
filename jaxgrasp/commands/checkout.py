"""``jaxgrasp checkout``: seed 002's checkout robot in simulation (tables, log, contact sheet)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["register", "run"]

SCENES = ("single", "cluttered", "very_cluttered")


def _size(text: str) -> tuple[int, int]:
    import argparse

    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--scan-size must be WIDTHxHEIGHT, got {text!r}") from None
    if w < 32 or h < 32:
        raise argparse.ArgumentTypeError(f"--scan-size must be at least 32x32, got {text!r}")
    return w, h


def register(subparsers) -> None:
    """Adds the ``checkout`` sub-command (no JAX or MuJoCo import here)."""
    p = subparsers.add_parser(
        "checkout", help="the autonomous checkout robot of seed 002, in simulation",
        description="Grasps items (planar-slices grasps on a depth frame, MuJoCo C), scans "
                    "them (2 MP renders, wrist rotations, zxing-cpp + OpenCV over 45-degree "
                    "image rotations), regrasps when no code is found and drops read items "
                    "into a bag. Prints each trial as it finishes; writes trials.json (per-"
                    "trial log) and contact_sheet.png (decoded views) under --out.",
    )
    p.add_argument("--scene", choices=SCENES, default="single",
                   help="single: the ten items x 5 orientations in turn; cluttered: 4-5 "
                        "items; very_cluttered: 5-7 items, touching or stacked")
    p.add_argument("--trials", type=int, default=1, help="number of trials (scenes)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenes and the planner")
    p.add_argument("--start", type=int, default=0, help="index of the first trial")
    p.add_argument("--out", default=None, help="output folder (default out/checkout/SCENE)")
    p.add_argument("--config", default=None, help="checkout YAML (configs/checkout/*.yaml)")
    p.add_argument("--scan-size", type=_size, default=None, metavar="WxH",
                   help="scan camera image size (default the config's 1600x1200)")
    p.add_argument("--workers", type=int, default=None,
                   help="decoding worker processes (default the config's; 0 = in process)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Runs the trials, printing one row each, then the summary; writes the files."""
    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    from jaxgrasp import runtime
    from jaxgrasp.checkout.config import CheckoutConfig
    from jaxgrasp.checkout.report import trial_record, write_contact_sheet, write_log
    from jaxgrasp.checkout.trials import run_trials

    overrides = {}
    if args.scan_size is not None:
        overrides.update(scan_width=args.scan_size[0], scan_height=args.scan_size[1])
    if args.workers is not None:
        overrides["workers"] = args.workers
    config = CheckoutConfig.from_yaml(args.config, **overrides)
    out = Path(args.out) if args.out else Path("out/checkout") / args.scene
    out.mkdir(parents=True, exist_ok=True)
    print(f"{'trial':<18} {'items':>5} {'ok':>3} {'regrasps':>8} {'hidden':>6} {'two':>3} "
          f"{'wrong':>5} {'plan':>6} {'sim':>5} {'render':>6} {'decode':>6} {'total':>6}")
    results, records = [], []
    totals = dict(items=0, ok=0, wrong=0)
    bar = runtime.progress(run_trials(args.scene, args.trials, seed=args.seed, config=config,
                                      start=args.start), total=args.trials, desc="checkout",
                           unit="trial")
    for result, seconds in bar:
        record = trial_record(result)
        record["wall_seconds"] = round(seconds, 3)
        results.append(result)
        records.append(record)
        s = result.seconds
        regrasps = sum(r.run.regrasps for r in result.runs)
        hidden = sum(r.hidden_regrasps for r in result.runs)
        two = sum(r.two_lifted for r in result.runs)
        line = (f"{result.scene:<18} {len(result.items):>5} {record['successes']:>3} "
                f"{regrasps:>8} {hidden:>6} {two:>3} {result.wrong_codes:>5} "
                f"{s['plan']:>6.1f} {s['simulate']:>5.1f} {s['render']:>6.1f} "
                f"{s['decode']:>6.1f} {seconds:>6.1f}")
        (bar.write if hasattr(bar, "write") else print)(line)
        totals["items"] += len(result.items)
        totals["ok"] += record["successes"]
        totals["wrong"] += result.wrong_codes
        meta = dict(scene_kind=args.scene, seed=args.seed, start=args.start,
                    config=config.as_dict())
        write_log(out / "trials.json", records, meta=meta)
    sheet = write_contact_sheet(out / "contact_sheet.png", results)
    print(f"overall {totals['ok']}/{totals['items']} items checked out (grasped, lifted, code "
          f"read, in the bag); wrong codes: {totals['wrong']}")
    print(f"wrote {out / 'trials.json'}" + (f" and {sheet}" if sheet else
                                            " (no decoded view: no contact sheet)"))
    return 0
