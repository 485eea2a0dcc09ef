"""``skyfactor simulate SCENE --out DIR [--epochs N] [--seed S]``: write a synthetic recording."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skyfactor simulate``."""
    parser.add_argument(
        "scene", metavar="SCENE", help="a built-in scene name (canyon-regular, ...) or a scene .toml"
    )
    parser.add_argument("--out", "-o", required=True, metavar="DIR", help="recording folder to write")
    parser.add_argument("--epochs", type=int, default=None, help="1 Hz GNSS epochs (default: the scene's)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (same seed, same files)")
    parser.add_argument("--no-sensors", action="store_true", help="GNSS and truth only, no ROS bag")


def run(args: argparse.Namespace) -> int:
    """Load the scene, simulate, write the folder and print a summary."""
    from .simulation import load_scene, simulate

    scene = load_scene(args.scene)
    res = simulate(scene, args.out, epochs=args.epochs, seed=args.seed, sensors=not args.no_sensors)
    s = res.stats
    print(
        f"{scene.name}: {res.epochs} epochs -> {res.out_dir} ({res.size_bytes / 1e6:.1f} MB, "
        f"{res.timing_s.get('total', 0.0):.1f} s)"
    )
    print(
        f"received {s['received_mean']:.2f}/epoch, LOS {s['los_mean']:.2f}, NLOS {s['nlos_mean']:.2f} "
        f"({100 * s['nlos_fraction']:.1f}% of received), LOS per epoch {s['min_los']:.0f}-{s['max_los']:.0f}"
    )
    return 0
