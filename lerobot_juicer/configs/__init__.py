"""`lerobot-train` configs shipped with the package, found by name: `juicer-config juicer_dp_cpu` prints the
path of `juicer_dp_cpu.json` for `lerobot-train --config_path=$(juicer-config juicer_dp_cpu)`.

    juicer_dp_paper   JUICER's sizes for a GPU: 224 px images, EMA, batch 256, 100k steps
    juicer_dp_cpu     state-only, small U-Net, language on, batch 64, 3000 steps on a CPU
    juicer_dp_quick   the policy and training sizes of `juicer-pipeline --preset=quick`
"""

import sys
from pathlib import Path

from lerobot_juicer.errors import UserError

CONFIG_DIR = Path(__file__).resolve().parent


def config_names() -> list[str]:
    """Names of the shipped configs (their file names without `.json`)."""
    return sorted(path.stem for path in CONFIG_DIR.glob("*.json"))


def config_path(name: str) -> Path:
    """Path of the shipped config `name` (with or without `.json`); a UserError names the choices."""
    path = CONFIG_DIR / f"{name.removesuffix('.json')}.json"
    if not path.is_file():
        raise UserError(f"no shipped config {name!r}; choose one of: {', '.join(config_names())}")
    return path


def main(argv: list[str] | None = None) -> None:
    """`juicer-config NAME` prints the config's path; without a name it lists the names."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) > 1 or any(arg.startswith("-") for arg in args):
        raise SystemExit(f"usage: juicer-config [NAME]; NAME is one of: {', '.join(config_names())}")
    try:
        lines = [str(config_path(args[0]))] if args else config_names()
    except UserError as e:
        raise SystemExit(f"juicer-config: {e}") from e
    sys.stdout.write("\n".join(lines) + "\n")
