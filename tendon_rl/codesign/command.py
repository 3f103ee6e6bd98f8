"""``python -m tendon_rl.codesign``: the search, its out directory, and the command line.

Writes into ``out``: ``codesign.json`` (the config it holds), after every generation
``generations/gen-NNNN.csv`` (its evaluations) and then ``state.json`` (what the optimiser was
asked and told up to that generation: numbers, never unpickled), then ``rescore.csv``, ``heldout.csv``, ``results.csv`` (every evaluation, the shared
columns), ``summary.json``, ``report.md`` and the figures. Every file is written whole or
not at all, so after Ctrl-C or ``kill -9`` the same command goes on after the last
completed generation and gives the same ``summary.json`` as an uninterrupted search.

Before the held-out test, the best candidate of each generation (each measured on its own
generation's seeds, some easier than others) is scored again, all on the same fresh seeds
(``rescore.csv``); the best of those is the one the held-out test evaluates.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from tendon_rl.codesign.config import NOT_IDENTITY, CodesignConfig
from tendon_rl import identity as identity_
from tendon_rl.commands import CONFIG_DIR, check_choices, resolver_text
from tendon_rl.config import body_numerics
from tendon_rl.errors import ConfigError, one_line_errors
from tendon_rl.fields import check, describe
from tendon_rl.files import write_atomic

# pandas, the report (scipy, rliable) and torch are imported once the config is checked, in the
# functions that use them: a bad value is refused in about a second.
MANIFEST = "codesign.json"
GENERATIONS = "generations"
STATE = "state.json"
STATE_FORMAT = "tendon_rl.codesign.state/1"
PICKLED_STATE = "state.pkl"  # the pickled optimiser of an older tendon_rl: never loaded
RESCORE = "rescore.csv"
HELDOUT = "heldout.csv"
TIMING = "timing.json"
# The version of a search's numbers, part of its identity: an out of an older version is
# refused, not mixed. 2: the held-out test's best candidate is chosen by re-scoring the best
# of each generation on shared fresh seeds (1, unrecorded: the lowest training objective).
# 3: G2P's maps compute every sum in a fixed order (algos.ensemble's exact kernel, issue 21).
NUMERICS = 3


def resolve(cfg: DictConfig) -> DictConfig:
    """Check the whole of ``cfg`` (:class:`ConfigError` naming the first field not allowed)."""
    check(cfg, CodesignConfig)
    return cfg


def identity(cfg: DictConfig) -> dict:
    """What a search's numbers depend on (not where it goes or how it is shown):
    :func:`tendon_rl.identity.of` and :data:`NUMERICS`; ``walk_search`` only for
    ``objective=walk`` (unused in the air)."""
    unused = () if cfg.objective == "walk" else ("walk_search",)
    return identity_.of(cfg, (*NOT_IDENTITY, *unused), body_numerics(cfg.body), numerics=NUMERICS)


def prepare_out(out: Path, cfg: DictConfig) -> None:
    """Make ``out`` hold ``cfg``'s search (a new one, or the same one to go on with), or raise
    :class:`ConfigError` before any work."""
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            held = identity_.read(manifest).get("identity", {})
        except ValueError as e:
            raise ConfigError(f"out={out}: {MANIFEST} is unreadable ({e}); choose another out") from None
        changed = identity_.differences(held, identity(cfg)) if isinstance(held, dict) else ["format"]
        if changed:
            raise ConfigError(f"out={out} holds a search of another config (differs in: {', '.join(changed)}); "
                              "choose another out, or the same config to resume it")
    elif (out / "results.csv").exists():
        raise ConfigError(f"out={out} holds a results.csv of something else; choose another out")
    try:
        (out / GENERATIONS).mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"out={out} is not a writable directory: {e.strerror or e}") from None
    if not manifest.exists():
        identity_.write(manifest, {"command": "codesign", "identity": identity(cfg),
                                   "config": OmegaConf.to_container(cfg, resolve=True)})


def _load_state(out: Path, cfg: DictConfig, m: int) -> dict:
    """The search after its last completed generation: ``{"generation": g, "search": searcher}``,
    the searcher a fresh one told the held generations again (:meth:`Search.replay`); a new
    search (generation -1) if the out holds none. Nothing in the out is run: the state is JSON."""
    from tendon_rl.codesign.search import make_search

    searcher = make_search(cfg, m)
    if (out / PICKLED_STATE).exists():
        raise ConfigError(f"{out / PICKLED_STATE} is the pickled search state of an older tendon_rl, which is "
                          "never loaded (unpickling could run code); delete the out to search again")
    path = out / STATE
    if not path.exists():
        return {"generation": -1, "search": searcher}
    try:
        state = json.loads(path.read_text())
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a search state of format {STATE_FORMAT}")
        history = state["history"]
        if state["generation"] != len(history) - 1 or not all(
                isinstance(h, dict) and set(h) == {"asked", "told"} for h in history):
            raise ValueError("its generations are not whole")
        searcher.replay(history)
    except Exception as e:  # noqa: BLE001 (anything unreadable means the same: unusable)
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ConfigError(f"{path} is unreadable ({type(e).__name__}: {why}); delete the out to search again") from None
    return {"generation": state["generation"], "search": searcher}


def _state_text(generation: int, searcher) -> str:
    return json.dumps({"format": STATE_FORMAT, "generation": generation, "history": searcher.history})


def _gen_path(out: Path, g: int) -> Path:
    return out / GENERATIONS / f"gen-{g:04d}.csv"


class Progress:
    """One line per generation on stderr, in the search's units."""

    def __init__(self, cfg, done: int):
        self.cfg, self.done, self.start = cfg, done, time.perf_counter()
        if cfg.progress and done:
            print(f"codesign: resuming after generation {done}/{cfg.generations} "
                  f"({done * cfg.popsize} evaluations done)", file=sys.stderr)

    def generation(self, g: int, best: float, best_k: str, physics_s: float, training_s: float) -> None:
        if not self.cfg.progress:
            return
        c = self.cfg
        unit = "" if c.objective == "walk" else " rad"
        elapsed = time.perf_counter() - self.start
        here = g + 1 - self.done
        rate = here * c.popsize / elapsed * 60
        eta = elapsed / here * (c.generations - g - 1)
        print(f"codesign: generation {g + 1}/{c.generations}, {(g + 1) * c.popsize}/{c.generations * c.popsize} "
              f"evaluations ({rate:.1f}/min, ETA {eta / 60:.1f} min + held-out): best so far {best:.4f}{unit} at "
              f"{best_k}; physics {physics_s:.0f} s, training {training_s:.0f} s", file=sys.stderr)


def search(cfg: DictConfig, out: Path) -> list:
    """Run (or go on with) the generations; their rows, one table per generation."""
    import pandas as pd

    from tendon_rl.codesign.evaluation import rows, score, training_seeds
    from tendon_rl.codesign.config import tendons
    from tendon_rl.codesign.report import best_trained
    from tendon_rl.codesign.search import stiffness_of
    from tendon_rl.report.schema import REQUIRED_COLUMNS, read_results

    m = len(tendons(cfg))
    state = _load_state(out, cfg, m)
    parts = [read_results(_gen_path(out, g)) for g in range(state["generation"] + 1)]
    timing = json.loads((out / TIMING).read_text()) if (out / TIMING).exists() else {}
    progress = Progress(cfg, state["generation"] + 1)
    lo, hi = cfg.range
    for g in range(state["generation"] + 1, cfg.generations):
        searcher = state["search"]
        ks = [stiffness_of(x, lo, hi) for x in searcher.ask()]
        unique = [list(k) for k in dict.fromkeys(map(tuple, ks))]  # equal K, equal numbers: scored once
        grid = [[float(k)] * m for k in cfg.grid] if g == 0 else []  # the grid on generation 0's seeds
        scores = score(cfg, unique + grid, training_seeds(cfg.seed, g, cfg.runs))
        objective = dict(zip(map(tuple, unique), scores.objective))
        searcher.tell([objective[tuple(k)] for k in ks])
        table = rows("codesign", cfg.objective, unique, scores.part(slice(0, len(unique))), g, list(range(cfg.runs)))
        if grid:
            table += rows("codesign_grid", cfg.objective, grid, scores.part(slice(len(unique), None)), g,
                          list(range(cfg.runs)))
        write_atomic(_gen_path(out, g), pd.DataFrame(table, columns=list(REQUIRED_COLUMNS)).to_csv(index=False))
        parts.append(read_results(_gen_path(out, g)))  # as a resumed search reads it: one path for both
        state = {"generation": g, "search": searcher}
        write_atomic(out / STATE, _state_text(g, searcher))
        timing[str(g)] = {"physics_s": scores.physics_s, "training_s": scores.training_s,
                          "runs": len(unique + grid) * cfg.runs}
        write_atomic(out / TIMING, json.dumps(timing, indent=2))
        best = best_trained(pd.concat(parts, ignore_index=True))
        progress.generation(g, best["training_mean"], best["condition"], scores.physics_s, scores.training_s)
    return parts


def _timed(out: Path, key: str, scores, runs: int) -> None:
    timing = json.loads((out / TIMING).read_text())
    timing[key] = {"physics_s": scores.physics_s, "training_s": scores.training_s, "runs": runs}
    write_atomic(out / TIMING, json.dumps(timing, indent=2))


def rescore(cfg: DictConfig, out: Path, searched):
    """The re-scoring rows: the best candidate of each generation, all on the same fresh seeds
    in one batch (``step``: the generation it was best in)."""
    import pandas as pd

    from tendon_rl.codesign.evaluation import rescore_seeds, rows, score
    from tendon_rl.codesign.report import generation_bests
    from tendon_rl.report.schema import REQUIRED_COLUMNS, read_results

    path = out / RESCORE
    if path.exists():
        return read_results(path)
    candidates = generation_bests(searched)
    if cfg.progress:
        print(f"codesign: the best of each generation ({len(candidates)}) scored again, {cfg.rescore_runs} runs",
              file=sys.stderr)
    ks = [c["stiffness"] for c in candidates]
    scores = score(cfg, ks, rescore_seeds(cfg.seed, cfg.rescore_runs))
    table = []
    for i, c in enumerate(candidates):
        table += rows("codesign_rescore", cfg.objective, [c["stiffness"]], scores.part(slice(i, i + 1)),
                      c["generation"], list(range(cfg.rescore_runs)))
    write_atomic(path, pd.DataFrame(table, columns=list(REQUIRED_COLUMNS)).to_csv(index=False))
    _timed(out, "rescore", scores, len(ks) * cfg.rescore_runs)
    return read_results(path)


def heldout(cfg: DictConfig, out: Path, searched):
    """The held-out rows: the best candidate (as re-scored), the grid's best uniform K and K = 0,
    one batch."""
    import pandas as pd

    from tendon_rl.codesign.config import tendons
    from tendon_rl.codesign.evaluation import heldout_seeds, rows, score
    from tendon_rl.codesign.report import best_candidate, best_grid
    from tendon_rl.report.schema import REQUIRED_COLUMNS, read_results

    path = out / HELDOUT
    if path.exists():
        return read_results(path)
    if cfg.progress:
        print(f"codesign: held-out test, {cfg.heldout_runs} runs", file=sys.stderr)
    best, grid = best_candidate(searched)["stiffness"], best_grid(searched)["stiffness"]
    m = len(tendons(cfg))
    ks = [list(k) for k in dict.fromkeys([tuple(best), (grid,) * m, (0.0,) * m])]
    scores = score(cfg, ks, heldout_seeds(cfg.seed, cfg.heldout_runs))
    table = rows("codesign_heldout", cfg.objective, ks, scores, 0, list(range(cfg.heldout_runs)))
    write_atomic(path, pd.DataFrame(table, columns=list(REQUIRED_COLUMNS)).to_csv(index=False))
    _timed(out, "heldout", scores, len(ks) * cfg.heldout_runs)
    return read_results(path)


def codesign(cfg: DictConfig) -> dict:
    """Search, test on held-out seeds and report into ``cfg.out``; returns the summary."""
    cfg = resolve(cfg)
    out = Path(cfg.out)
    prepare_out(out, cfg)
    import pandas as pd

    from tendon_rl.codesign.report import summarize, write_report
    from tendon_rl.report.schema import read_results

    start = time.perf_counter()
    searched = pd.concat(search(cfg, out), ignore_index=True)
    searched = pd.concat([searched, rescore(cfg, out, searched)], ignore_index=True)
    results = pd.concat([searched, heldout(cfg, out, searched)], ignore_index=True)
    write_atomic(out / "results.csv", results.to_csv(index=False))
    results = read_results(out / "results.csv")
    summary = summarize(results, cfg)
    identity_.write(out / "summary.json", summary)
    write_report(out, results, summary, json.loads((out / TIMING).read_text()), cfg)
    h = summary["heldout"]
    what = "walk success rate" if cfg.objective == "walk" else f"{cfg.objective} RMSE (rad)"
    print(f"codesign: {summary['evaluations']} evaluations in {time.perf_counter() - start:.0f} s; best K = "
          f"{'/'.join(f'{k:g}' for k in summary['best']['stiffness'])} N/m: held-out {what} "
          f"{h['best']['mean']:.4f} vs grid K={h['grid_best']['stiffness']:g} {h['grid_best']['mean']:.4f}, "
          f"K=0 {h['k0']['mean']:.4f} -> {out}/summary.json, report.md")
    return summary


def help_text(root: DictConfig) -> str:
    lines = ["python -m tendon_rl.codesign [OVERRIDE ...]   (--cfg job: the composed config)", "",
             "Searches the stiffness of each actuated tendon of the body (the leg's T0, T1, T2) with CMA-ES (or "
             "Optuna), each candidate scored by G2P runs;", "then tests the best, the best uniform K of the grid and K = 0 on held-out "
             "seeds.", "", "Fields (name=value now, what it is [unit]; what is allowed):"]
    return "\n".join(lines + describe(CodesignConfig, values=root))


OmegaConf.register_new_resolver("tendon_rl.codesign_help", lambda *, _root_: resolver_text(help_text(_root_)),
                                replace=True)


@hydra.main(version_base=None, config_path=CONFIG_DIR, config_name="codesign")
def _main(cfg: DictConfig) -> None:
    with one_line_errors("tendon_rl.codesign", "the completed generations are kept, and the same command "
                         "goes on after them", cfg.out):
        codesign(cfg)


def main() -> None:
    from tendon_rl.envs import bodies

    with one_line_errors("tendon_rl.codesign", "nothing was run", "."):
        check_choices(sys.argv[1:], "body", bodies.names())
    _main()


