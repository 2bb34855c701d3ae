"""Redraw docs/hv_diagram.png, the README's figure, from the main job's store (run `hv run --out out` first)."""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from pipeline.report.build import run_products

DOCS = Path(__file__).resolve().parent.parent / "docs"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("store", nargs="?", default="out/quick.zarr",
                        help="the main job's store (default out/quick.zarr)")
    parser.add_argument("--out", default=str(DOCS / "hv_diagram.png"),
                        help="the PNG to write (default docs/hv_diagram.png)")
    args = parser.parse_args(argv)
    store = Path(args.store)
    if not (store / "zarr.json").is_file():
        print(f"{store}: no sweep store there; run `hv run --out {store.parent}` first", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        files = [f for f in run_products(store, tmp) if f.name == "hv_diagram.png"]
        if not files:
            print(f"{store}: holds several diagrams; the README's figure is the main job's one", file=sys.stderr)
            return 2
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(files[0], args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
