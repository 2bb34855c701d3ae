"""Where the project's data files live (configs/ beside the packages)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "configs"
VEHICLE_CONFIG = CONFIG_DIR / "xv15.yaml"
GTRS_DIR = CONFIG_DIR / "gtrs"
AERO_FITS_JSON = CONFIG_DIR / "aero_fits.json"
PAPER_TARGETS = CONFIG_DIR / "paper_targets.yaml"
