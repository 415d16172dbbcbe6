"""``python -m hw_sim.fighter OUTDIR``: simulate RC and WUT at Mach 0.6/0.7/0.8/1.0, 8 km.

Writes ``<manoeuvre>_m<mach>.csv`` (canonical log), ``.thrust.csv``, ``.truth.csv`` and one
``aircraft.toml`` per directory (the files ``benchctl flight drag-polar`` finds by default).
``--manoeuvre po`` flies the push-over; ``--mismatch SEED`` flies the model-mismatch preset
(:func:`hw_sim.fighter.mismatch.mismatch_config`, the same secrets for every flight of the
seed) and also writes each run's secrets to ``<manoeuvre>_m<mach>.secrets.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hw_sim.fighter.config import MANOEUVRES, FighterConfig
from hw_sim.fighter.mismatch import mismatch_config
from hw_sim.fighter.output import write
from hw_sim.fighter.sim import simulate


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hw_sim.fighter", description=__doc__)
    p.add_argument("outdir", help="directory for the files")
    p.add_argument("--manoeuvre", "--manoeuvres", choices=MANOEUVRES, action="append",
                   help="rc, wut or po (push-over); repeatable (default: rc and wut)")
    p.add_argument("--mach", type=float, action="append")
    p.add_argument("--rate-hz", type=float, default=50.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--dynamics", choices=("point", "rigid"), default="rigid",
                   help="rigid body flown by the FBW laws (default) or point mass")
    p.add_argument("--mismatch", type=int, metavar="SEED",
                   help="the model-mismatch preset drawn from SEED (rigid; overrides --seed)")
    a = p.parse_args(argv)
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)
    for man in a.manoeuvre or ("rc", "wut"):
        for mach in a.mach or (0.6, 0.7, 0.8, 1.0):
            if a.mismatch is not None:
                cfg = mismatch_config(man, mach, a.mismatch, rate_hz=a.rate_hz)
            else:
                cfg = FighterConfig(manoeuvre=man, mach=mach, rate_hz=a.rate_hz, seed=a.seed,
                                    dynamics=a.dynamics)
            run = simulate(cfg)
            stem = out / f"{man}_m{mach:g}"
            write(run, f"{stem}.csv", f"{stem}.thrust.csv", f"{stem}.truth.csv",
                  out / "aircraft.toml")
            if a.mismatch is not None:
                secrets = {"hidden_truth": run.hidden_truth(),
                           "terms_present": run.terms_present()}
                Path(f"{stem}.secrets.json").write_text(json.dumps(secrets, indent=1) + "\n",
                                                        encoding="utf-8")
            print(f"{stem}.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
