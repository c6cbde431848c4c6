"""``uvdp tune``: a controller's search space tuned on the train split (Optuna;
``uvdp_mj.studies.study.tune``), into best.toml, trials.parquet, tune.json and a figure."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "tune"


def register(sub) -> None:
    t = sub.add_parser(NAME, help="tune a controller's search space on the train split (Optuna)")
    t.add_argument("target", help="a scenario file, or a suite folder (its train split)")
    t.add_argument("--controller", required=True)
    t.add_argument(
        "--preset", help="the starting preset (trial 0; default: the controller's 'default')"
    )
    t.add_argument("--trials", type=int, required=True)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, help="output directory")
    t.add_argument("--no-cache", action="store_true", help="run the anchor's cells again")
    t.add_argument("--workers", type=int, default=1)
    t.add_argument("--scheduler", help=common.SCHEDULER_HELP)
    common.add_set(t)
    t.set_defaults(func=cmd)


def cmd(args) -> int:
    done = run_tuning(
        args.target, args.controller, preset=args.preset, trials=args.trials, seed=args.seed,
        out=args.out, workers=args.workers, scheduler=args.scheduler, sets=args.set,
        cache=not args.no_cache,
    )  # fmt: skip
    return report(done)


@dataclass(frozen=True)
class TuneDone:
    """A finished ``uvdp tune``: the controller spec, the train files, ``study.tune``'s result,
    the wall time (s) and the output directory (None: every trial diverged, nothing written)."""

    name: str
    preset: str | None
    files: list
    result: dict
    wall_time: float
    out: Path | None


def run_tuning(target, controller: str, *, preset=None, trials: int, seed: int = 0, out,
               workers: int = 1, scheduler=None, sets=(), cache: bool = True) -> TuneDone:  # fmt: skip
    """Tune ``controller`` (starting from ``preset``, default its 'default') on scenario file
    ``target`` or a suite folder's train split, ``trials`` trials seeded ``seed``; write best.toml,
    trials.parquet, tune.json and convergence.png into ``out`` atomically, unless every trial
    diverged."""
    from uvdp_mj.interfaces.output import check_replaceable
    from uvdp_mj.studies import study

    common.check_workers(workers)
    files = train_files(Path(target))
    name, preset = study.parse_spec(controller + (f":{preset}" if preset else ""))
    if preset is None:
        preset = study.default_preset(name)
        if preset is not None:
            print(f"uvdp tune: starting from preset '{preset}' (no --preset)", file=sys.stderr)
    out = Path(out)
    check_replaceable(out, "best.toml")
    try:
        import pyarrow  # noqa: F401  (trials.parquet)
    except ImportError:
        raise UvdpInputError("uvdp tune needs pyarrow: pip install 'uvdp-mj[dask]'") from None
    bar = common.Progress(trials, "trial", f"tune {study.spec_label(name, preset)}")

    def progress(k, total, obj, best):
        bar.update(1, f"objective {obj:.4g}, best {best:.4g}")

    t0 = time.perf_counter()
    try:
        res = study.tune(
            files, name, preset, trials=trials, seed=seed, workers=workers, scheduler=scheduler,
            sets=list(sets or []), progress=progress, cache=cache,
        )  # fmt: skip
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    if res["best"] is None:
        return TuneDone(name, preset, files, res, wall, None)
    write_tuning(res, files, wall, out)
    return TuneDone(name, preset, files, res, wall, out)


def train_files(target: Path) -> list[Path]:
    if target.is_dir():
        from uvdp_mj.studies import study

        files = study.suite_files(target, split="train")
        if not files:
            raise UvdpInputError(f"{target}: no scenario with scenario.split = 'train'")
        return files
    if target.is_file():
        return [target]
    raise UvdpInputError(f"{target}: file or directory not found")


def write_tuning(res: dict, files: list, wall: float, out: Path) -> None:
    """best.toml, trials.parquet, tune.json and convergence.png, staged and swapped in together."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from uvdp_mj.interfaces.output import staged_dir, write_json
    from uvdp_mj.simulation.metrics import clean
    from uvdp_mj.studies import study

    with staged_dir(out, "best.toml") as tmp:
        (tmp / "best.toml").write_text(study.best_toml(res))
        pq.write_table(pa.Table.from_pylist(res["trials"]), tmp / "trials.parquet")
        write_json(
            tmp / "tune.json",
            clean({k: res[k] for k in ("controller", "preset", "seed", "best_objective",
                                        "start_objective", "definition")}
                  | {"scale": res["best"]["scale"], "train": [str(f) for f in files],
                     "trials": len(res["trials"]), "wall_time": wall}),
        )  # fmt: skip
        try:
            study.tune_figure(res, tmp / "convergence.png")
        except ImportError:
            common.warn("no matplotlib: convergence.png not written")


def report(done: TuneDone) -> int:
    from uvdp_mj.studies import study

    res, name, out = done.result, done.name, done.out
    if out is None:
        print("uvdp tune: every trial diverged", file=sys.stderr)
        return common.EXIT_FAILED
    print(
        f"tune {study.spec_label(name, done.preset)}: {len(res['trials'])} trials on "
        f"{len(done.files)} scenario(s) in {done.wall_time:.0f} s; objective "
        f"{res['start_objective']:.4g} (start) → {res['best_objective']:.4g} (best)"
    )
    print("multipliers: " + ", ".join(f"{k} {v:.4g}" for k, v in res["best"]["scale"].items()))
    print(
        f"best:   {out / 'best.toml'}   (run it on any vehicle: "
        f'[controller] name = "{name}", preset = "tuned:{(out / "best.toml").resolve()}")'
    )
    print(f"trials: {out / 'trials.parquet'}")
    return common.EXIT_OK
