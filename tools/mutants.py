"""Plant small, plausible bugs one at a time and see whether the suite catches them.

    python tools/mutants.py                      # every mutant, against this checkout
    python tools/mutants.py --ref 6bd9b25        # against the tree of a commit (e.g. an older suite)
    python tools/mutants.py --only gae_lambda_is_gamma,value_clip_off

Each mutant is a textual edit of one source line (it must match exactly once, so a
drifted mutant is reported, not silently skipped). The tree is copied to a scratch
directory first and the mutants are applied there, one at a time, so an interrupted
run never leaves the checkout mutated. For each mutant the tests it names that exist
in that tree are run (``pytest -x``); the mutant is CAUGHT when they fail, SURVIVED when
they pass. Last line: ``caught: X/N``.
"""

from __future__ import annotations

import argparse
import queue
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]  # test files (or file::test), relative to the repository root
    k: str | None = None  # pytest -k expression: leave out the slow tests that cannot see this mutant


PPO = ("tests/test_ppo.py", "tests/test_ppo_behaviour.py")
PPO_K = "published or anneal or gae or surrogate or value or entropy or learns or advantage"
G2P = ("tests/test_g2p.py", "tests/test_g2p_behaviour.py")
SEEDS = ("tests/test_batched.py", "tests/test_g2p.py", "tests/test_interfaces.py", "tests/test_seeding.py")
SEEDS_K = "seed or stream or noise or babbling_collector"
RUNS = ("tests/test_reproduce.py", "tests/test_determinism.py", "tests/test_experiment_rows.py")
RUNS_K = "stiffness_sweep or g2p_alone or paired or monte_carlo"
CLAIMS = ("tests/test_report.py", "tests/test_claims.py")


def _m(name, file, old, new, tests, k=None):
    return Mutant(name, file, old, new, tests, k)


MUTANTS = [
    # The twelve of issue 9.
    _m("gae_lambda_is_gamma", "tendon_rl/algos/ppo/learner.py", "lmbda=cfg.lmbda,", "lmbda=cfg.gamma,", PPO, PPO_K),
    _m("value_clip_off", "tendon_rl/algos/ppo/learner.py", "clip_value=True,", "clip_value=False,", PPO, PPO_K),
    _m("map_ignores_an_input", "tendon_rl/algos/ensemble.py", "x = x.reshape(shape[0], -1, shape[-1])\n",
       "x = x.reshape(shape[0], -1, shape[-1]) * (torch.arange(shape[-1]) != 5 if shape[-1] == 6 else 1)\n",
       G2P, "inverse_map or input or held_out or refinement"),
    _m("refinement_pairs_the_wrong_activation", "tendon_rl/algos/g2p/core.py",
       'command = attempt["command"][:, start:].clone()', 'command = attempt["command"][:, start - 1:-1].clone()',
       G2P, "refinement"),
    _m("adaptation_starts_from_the_wrong_map", "tendon_rl/experiments/adaptation.py",
       'babbled.select([j + (R if cond[0] == "B" else 0)', 'babbled.select([j + (R if cond[2] == "B" else 0)',
       ("tests/test_reproduce.py", "tests/test_g2p_behaviour.py"), "adaptation"),
    _m("batch_shares_one_generator", "tendon_rl/envs/batched.py",
       "self._rngs = seeding.generators(seed, self.num_envs, seeding.ENV)",
       "self._rngs = seeding.generators(seed, 1, seeding.ENV) * self.num_envs", SEEDS, SEEDS_K),
    _m("every_stream_the_same", "tendon_rl/seeding.py", "np.random.default_rng([s, stream])",
       "np.random.default_rng([s, 0])", SEEDS, SEEDS_K),
    _m("monte_carlo_runs_identical", "tendon_rl/seeding.py", "return seed * 1_000_000 + run",
       "return seed * 1_000_000", RUNS, RUNS_K),
    _m("hip_and_knee_swapped", "tendon_rl/experiments/common.py", "dict(zip(joints, rmse))",
       "dict(zip(joints, rmse[::-1]))", ("tests/test_reproduce.py", "tests/test_determinism.py",
                                              "tests/test_experiment_rows.py"), "stiffness_sweep or g2p_alone or rows"),
    _m("warnings_never_flag_divergence", "tendon_rl/envs/tasks.py",
       "return rose | folded | ~finite", "return folded | ~finite",
       ("tests/test_batched.py", "tests/test_interfaces.py", "tests/test_faults.py", "tests/test_fault_paths.py"),
       "diverg"),
    _m("batch_without_digest_is_complete", "tendon_rl/reproduce.py",
       "if not path.exists() or not digest.exists():\n        return None\n",
       "if not path.exists():\n        return None\n    if not digest.exists():\n        return read_results(path)\n",
       ("tests/test_resume.py", "tests/test_fault_paths.py"), "damaged or digest or killed_experiment_resumes"),
    _m("claim2_ci_rule_dropped", "tendon_rl/report/stiffness_sweep.py", "good = c.mean_diff < 0 and c.ci_hi < 0",
       "good = c.mean_diff < 0", CLAIMS, "claim"),
    # More of our own.
    _m("sigmoid_rounds_by_position", "tendon_rl/algos/ensemble.py", '"sigmoid": _Sigmoid.apply',
       '"sigmoid": torch.sigmoid', ("tests/test_g2p.py", "tests/test_determinism.py",
                                    "tests/test_batch_independence.py"), "alone"),
    _m("entropy_bonus_sign_flipped", "tendon_rl/algos/ppo/learner.py", "entropy_coeff=cfg.entropy,",
       "entropy_coeff=-cfg.entropy,", PPO, PPO_K),
    _m("value_coefficient_ignored", "tendon_rl/algos/ppo/learner.py", "critic_coeff=cfg.value_coef * 0.5,",
       "critic_coeff=cfg.value_coef,", PPO, PPO_K),
    _m("advantages_not_centred", "tendon_rl/algos/ppo/learner.py", 'mb["advantage"] = (adv - adv.mean(1, keepdim=True))',
       'mb["advantage"] = (adv - 0 * adv.mean(1, keepdim=True))', PPO, PPO_K),
    _m("ppo_update_never_steps", "tendon_rl/algos/ppo/learner.py", "                self.optimizer.step()\n",
       "                pass\n", PPO, PPO_K),
    _m("sac_networks_never_step", "tendon_rl/algos/sac.py", "for opt in optimisers:", "for opt in optimisers[2:]:",
       ("tests/test_algorithms.py", "tests/test_sac_behaviour.py"), "sac"),
    # The split not applied: epochs draw from the first 80 % of the data as given, about a
    # fifth of them validation samples. (``data[rows, split]`` would be an equivalent mutant:
    # the epochs' permutations of range(n_train) reach only its first n_train entries.)
    _m("map_trains_on_validation_too", "tendon_rl/algos/g2p/inverse_map.py",
       "train = data[rows, split[:, :n_train]]", "train = data", G2P, "protocol or held_out or refinement"),
    _m("refinement_keeps_the_first_fifth", "tendon_rl/algos/g2p/core.py",
       "start = int(round(self.cfg.refine_drop * kin.shape[1]))", "start = 0", G2P, "refinement"),
    _m("refinement_pairs_the_wrong_kinematics", "tendon_rl/algos/g2p/core.py",
       "kinematics=torch.as_tensor(kin[:, start:], dtype=torch.float32)",
       "kinematics=torch.as_tensor(kin[:, start - 1:-1], dtype=torch.float32)", G2P, "refinement"),
    _m("runs_not_paired_across_k", "tendon_rl/experiments/stiffness_sweep.py",
       "seeds = [run_seed(cfg.seed, i) for _, i in members]",
       "seeds = [run_seed(cfg.seed, i + int(k)) for k, i in members]", RUNS, RUNS_K),
    _m("claim2_ci_touching_0_counts_as_below", "tendon_rl/report/stiffness_sweep.py", "good = c.mean_diff < 0 and c.ci_hi < 0",
       "good = c.mean_diff < 0 and c.ci_hi <= 0", CLAIMS, "claim"),
    _m("claim3_ci_touching_0_does_not_contain_it", "tendon_rl/report/adaptation.py", "ci0 = c.n > 1 and c.ci_lo <= 0 <= c.ci_hi",
       "ci0 = c.n > 1 and c.ci_lo < 0 < c.ci_hi", CLAIMS, "claim"),
    _m("claim5_ci_touching_0_counts_as_above", "tendon_rl/report/locomotion_ppo.py",
       "good = (d.mean_diff > 0 and d.ci_lo > 0) if want_higher", "good = (d.mean_diff > 0 and d.ci_lo >= 0) if want_higher",
       CLAIMS, "claim"),
    _m("claim4_rate_at_the_minimum_fails", "tendon_rl/report/locomotion_g2p.py", "below = [k for k in ks[:-1] if rate[k] < min_rate]",
       "below = [k for k in ks[:-1] if rate[k] <= min_rate]", CLAIMS, "claim"),
    _m("value_clip_not_annealed", "tendon_rl/algos/ppo/learner.py", "self.loss.clip_value.fill_(self.cfg.clip * frac)",
       "self.loss.clip_value.fill_(self.cfg.clip)", PPO, PPO_K),
    # Issue 23's: identity and digests, the batches' resume, the vector env's autoreset,
    # checkpoint split/join, the hand-written rollout and per-run gradient clipping.
    _m("digest_depends_on_key_order", "tendon_rl/identity.py", "json.dumps(identity, sort_keys=True).encode()",
       "json.dumps(identity).encode()", ("tests/test_digests.py",)),
    _m("identity_keeps_what_is_not_identity", "tendon_rl/identity.py", "for k in names if k not in ignore}",
       "for k in names}", ("tests/test_digests.py", "tests/test_faults.py"), "digest or identity or another_config"),
    _m("differences_names_only_the_held_parts", "tendon_rl/identity.py", "for k in {*held, *now} if",
       "for k in {*held} if", ("tests/test_digests.py", "tests/test_reproduce.py"), "differ or numbers_changed"),
    _m("complete_batch_reused_without_its_digest_checked", "tendon_rl/reproduce.py",
       "if hashlib.sha256(path.read_bytes()).hexdigest() != digest.read_text().strip():",
       "if not digest.read_text().strip():", ("tests/test_resume.py",), "damaged"),
    _m("a_batch_of_other_runs_taken_as_complete", "tendon_rl/reproduce.py",
       'return f"runs-{runs.start:05d}-{runs.stop - 1:05d}"', 'return f"runs-{runs.start:05d}"',
       ("tests/test_resume.py",), "other_runs"),
    _m("truncated_episodes_never_autoreset", "tendon_rl/envs/vector.py", "self._autoreset = terminated | truncated",
       "self._autoreset = terminated", ("tests/test_vector.py",), "autoreset"),
    _m("next_step_autoreset_keeps_the_ended_reward", "tendon_rl/envs/vector.py", "            reward[~stepped] = 0.0\n",
       "", ("tests/test_vector.py",), "autoreset"),
    _m("split_state_gives_a_group_the_first_simulations", "tendon_rl/envs/batched.py",
       'part = {"sim": state["sim"][rows],', 'part = {"sim": state["sim"][:rows.stop - rows.start],',
       ("tests/test_ppo.py", "tests/test_batched.py"), "groups or state"),
    _m("join_states_keeps_the_first_envs_streams", "tendon_rl/envs/batched.py",
       '"rngs": [r for s in states for r in s["rngs"]]}', '"rngs": first["rngs"]}',
       ("tests/test_ppo.py", "tests/test_batched.py"), "groups or state"),
    _m("checkpoint_shares_adams_step_between_groups", "tendon_rl/algos/ppo/checkpoint.py",
       "value[rows] if cut else value.clone() if isinstance(value, torch.Tensor) else value",
       "value[rows] if cut else value", ("tests/test_ppo.py",), "groups"),
    _m("checkpoint_keeps_the_first_groups_generators", "tendon_rl/algos/ppo/checkpoint.py",
       'out[key] = [g for p in parts for g in p[key]]', "out[key] = first", ("tests/test_ppo.py",), "groups"),
    _m("rollout_next_observation_is_the_restarts", "tendon_rl/algos/ppo/rollout.py",
       "                next_observation[:, t] = obs\n                reward[:, t, 0], done[:, t] = r, d\n"
       "                ended = np.flatnonzero(d[:, 0])\n                if len(ended):\n"
       "                    obs = self._observation(env.restart(ended))\n",
       "                reward[:, t, 0], done[:, t] = r, d\n                ended = np.flatnonzero(d[:, 0])\n"
       "                if len(ended):\n                    obs = self._observation(env.restart(ended))\n"
       "                next_observation[:, t] = obs\n", ("tests/test_ppo.py",), "collector"),
    _m("rollout_log_prob_of_the_mean", "tendon_rl/algos/ppo/rollout.py", ".log_prob(action).sum(-1)",
       ".log_prob(loc).sum(-1)", ("tests/test_ppo.py",), "collector"),
    _m("grad_clip_over_all_runs_together", "tendon_rl/algos/ppo/learner.py",
       "g.pow(2).reshape(g.shape[0], -1).sum(1) for g in grads", "g.pow(2).sum().expand(g.shape[0]) for g in grads",
       ("tests/test_ppo.py",), "clip"),
    _m("grad_clip_per_parameter_not_per_run", "tendon_rl/algos/ppo/learner.py",
       "        g.mul_(factor.reshape(-1, *[1] * (g.dim() - 1)))\n",
       "        own = g.pow(2).reshape(g.shape[0], -1).sum(1).sqrt()\n"
       "        g.mul_((max_norm / (own + 1e-6)).clamp(max=1.0).reshape(-1, *[1] * (g.dim() - 1)))\n",
       ("tests/test_ppo.py",), "clip"),
    _m("grad_clip_not_applied_in_the_update", "tendon_rl/algos/ppo/learner.py",
       "norms = per_run_clip_(self.params, c.max_grad_norm)", 'norms = per_run_clip_(self.params, float("inf"))',
       ("tests/test_ppo.py",), "clip"),
]


def copy_tree(ref: str | None, dest: Path) -> None:
    """The checkout's files (tracked and untracked, not ignored), or commit ``ref``'s tree, into ``dest``."""
    if ref:
        archive = subprocess.run(["git", "archive", ref], cwd=ROOT, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
        return
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dest / f)


def run_mutant(tree: Path, m: Mutant, timeout: float, old: frozenset = frozenset()) -> tuple[str, float, str]:
    path = tree / m.file
    if not path.exists():
        return "NOT APPLICABLE (no such file)", 0.0, ""
    source = path.read_text()
    if source.count(m.old) != 1:
        return f"NOT APPLICABLE (text found {source.count(m.old)} times)", 0.0, ""
    tests = [t for t in m.tests if (tree / t.split("::")[0]).exists() and t.split("::")[0] not in old]
    if not tests:
        return "NOT APPLICABLE (no test file)", 0.0, ""
    path.write_text(source.replace(m.old, m.new))
    env = dict(os.environ, PYTHONPATH=str(tree), MUJOCO_GL="disable", WANDB_MODE="disabled", PYTHONDONTWRITEBYTECODE="1")
    start = time.perf_counter()
    try:
        select = ["-k", m.k] if m.k else []
        p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *select, *tests],
                           cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
        rc, tail = p.returncode, p.stdout.strip().splitlines()[-1:] or [""]
    except subprocess.TimeoutExpired:
        rc, tail = -1, ["timeout"]
    finally:
        path.write_text(source)
    elapsed = time.perf_counter() - start
    status = {0: "SURVIVED", 1: "CAUGHT", 5: "SURVIVED"}.get(rc, f"ERROR (pytest exit {rc})")  # 5: none selected
    return status, elapsed, tail[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", help="a commit whose tree (code and tests) to mutate; default: this checkout")
    ap.add_argument("--only", help="comma-separated mutant names")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant's test run")
    ap.add_argument("--new-since", metavar="REF", help="run only the test files that commit REF does not have "
                    "(a mutant the older tests caught stays caught: the tests are kept)")
    ap.add_argument("--jobs", type=int, default=1, help="mutants tested at once, each in its own copy")
    args = ap.parse_args()
    chosen = MUTANTS if not args.only else [m for m in MUTANTS if m.name in args.only.split(",")]
    old = frozenset()
    if args.new_since:
        old = frozenset(subprocess.run(["git", "ls-tree", "-r", "--name-only", args.new_since, "tests/"], cwd=ROOT,
                                       check=True, capture_output=True, text=True).stdout.split())
    with tempfile.TemporaryDirectory(prefix="tendon_rl-mutants-") as scratch:
        trees = queue.Queue()
        for w in range(args.jobs):
            tree = Path(scratch) / str(w)
            tree.mkdir()
            copy_tree(args.ref, tree)
            trees.put(tree)

        def one(m):
            tree = trees.get()
            try:
                return run_mutant(tree, m, args.timeout, old)
            finally:
                trees.put(tree)

        with ThreadPoolExecutor(args.jobs) as pool:
            results = pool.map(one, chosen)
            caught = 0
            for m, (status, elapsed, tail) in zip(chosen, results):
                caught += status == "CAUGHT"
                print(f"{m.name:45s} {status:10s} {elapsed:6.1f} s  {tail}", flush=True)
    print(f"caught: {caught}/{len(chosen)}")


if __name__ == "__main__":
    main()
