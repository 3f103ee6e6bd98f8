"""``hydra/launcher=ray``: run each job of a Hydra sweep as a Ray task.

``python -m tendon_rl.train -m hydra/launcher=ray stiffness=0,2000 seed=0,1`` starts a
local Ray instance for the sweep; ``hydra.launcher.address=auto`` (a machine that joined
a cluster with ``ray start``), ``HOST:6379`` or ``ray://HOST:10001`` runs the jobs on an
existing cluster. Each job reserves ``hydra.launcher.num_cpus`` CPUs (and ``num_gpus``
GPUs), so Ray runs as many at once as the cluster has room for.

Modelled on hydra-joblib-launcher: each job's config is composed here, in the driver, and
run with Hydra's own :func:`hydra.core.utils.run_job` inside a ``ray.remote`` task, in the
driver's working directory when that node has it (``out`` should be a shared filesystem
on a cluster of several machines). A job that exits (``SystemExit``: a config error the
job already printed) does not stop the others; the sweep exits with its code once all
have finished, as with joblib. Each job's output is printed by the driver as the job ends.
Only Ray core is needed (``pip install ray``, or ``pip install -e '.[ray]'``; ``ray[client]``
for a ``ray://`` address), imported only when a sweep uses this launcher.
"""

# (no `from __future__ import annotations`: Hydra scans this module outside sys.modules, where
# dataclasses cannot resolve string annotations)

import importlib
import io
import logging
import os
import runpy
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict

log = logging.getLogger(__name__)


@dataclass
class RayLauncherConf:
    _target_: str = "hydra_plugins.tendon_rl_ray_launcher.ray_launcher.RayLauncher"
    # null: start a local Ray instance for this sweep (stopped after it); auto: the cluster this
    # machine joined with `ray start`; HOST:6379: a cluster's head; ray://HOST:10001: through Ray
    # Client (needs pip install 'ray[client]')
    address: Optional[str] = None
    # CPUs and GPUs each job reserves: Ray runs as many jobs at once as the cluster has room for
    num_cpus: float = 1
    num_gpus: float = 0
    # CPUs of the local instance (address=null); null: all of this machine's
    local_cpus: Optional[int] = None
    # more keyword arguments of ray.init (e.g. runtime_env) and of ray.remote (e.g. memory,
    # max_retries) for each job: +hydra.launcher.init.NAME=VALUE
    init: Dict[str, Any] = field(default_factory=dict)
    remote: Dict[str, Any] = field(default_factory=dict)


ConfigStore.instance().store(group="hydra/launcher", name="ray", node=RayLauncherConf,
                             provider="tendon_rl")


class RayLauncher(Launcher):
    def __init__(self, address: Optional[str] = None, num_cpus: float = 1, num_gpus: float = 0,
                 local_cpus: Optional[int] = None, init: Optional[Dict[str, Any]] = None,
                 remote: Optional[Dict[str, Any]] = None) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.num_gpus = num_gpus
        self.local_cpus = local_cpus
        self.init = _plain(init)
        self.remote = _plain(remote)
        self.config: Optional[DictConfig] = None
        self.task_function: Optional[TaskFunction] = None
        self.hydra_context: Optional[HydraContext] = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.task_function = task_function
        self.hydra_context = hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        assert self.config is not None and self.task_function is not None and self.hydra_context is not None
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir)).absolute()
        sweep_dir.mkdir(parents=True, exist_ok=True)

        # With Ray's forwarding turned on (+hydra.launcher.init.log_to_driver=true), each job's
        # summary line stays its own rather than folded with the others into "[repeated Nx
        # across cluster]"; and no usage statistics leave the machine.
        os.environ.setdefault("RAY_DEDUP_LOGS", "0")
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray
        except ImportError as e:
            raise ImportError(f"hydra/launcher=ray needs Ray: pip install -e '.[ray]' (or pip install ray); {e}") from None

        started = not ray.is_initialized()
        replay = True  # each job's output, printed here when it ends
        if started:
            # log_to_driver: each job's output comes back with its result, printed below, so
            # Ray's own forwarding (live, prefixed, racing the end of the sweep) is off unless
            # asked for (+hydra.launcher.init.log_to_driver=true: then only Ray's is shown)
            kwargs = {"log_to_driver": False, **self.init}
            if self.address is None:  # a new instance of our own, even where a cluster runs
                kwargs.setdefault("address", "local")
                kwargs.setdefault("num_cpus", self.local_cpus)
                kwargs.setdefault("include_dashboard", False)
            else:
                kwargs.setdefault("address", self.address)
            replay = not kwargs["log_to_driver"]
            log.info(f"Ray: ray.init({', '.join(f'{k}={v!r}' for k, v in kwargs.items())})")
            ray.init(**kwargs)
        try:
            options = {"num_cpus": self.num_cpus, "num_gpus": self.num_gpus, **self.remote}
            log.info(f"Ray is launching {len(job_overrides)} jobs ({options}) on "
                     f"{ray.cluster_resources().get('CPU', 0):g} CPUs, sweep output dir: {sweep_dir}")
            task = ray.remote(_execute_job).options(**options)
            shared = ray.put((self.hydra_context, self.task_function, Singleton.get_state(), _main_module(),
                              os.getcwd()))
            pending = []
            for i, overrides in enumerate(job_overrides):
                idx = initial_job_idx + i
                log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
                sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
                with open_dict(sweep_config):
                    sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
                    sweep_config.hydra.job.num = idx
                    # the same directory whatever a worker's working directory is
                    sweep_config.hydra.sweep.dir = str(Path(str(sweep_config.hydra.sweep.dir)).absolute())
                pending.append(task.remote(shared, sweep_config))
            # Each job's output, printed here as the job ends, whole and unprefixed (as with joblib)
            index = {ref: i for i, ref in enumerate(pending)}
            results: list = [None] * len(pending)
            waiting = list(pending)
            while waiting:
                done, waiting = ray.wait(waiting, num_returns=1)
                kind, value, out, err = ray.get(done[0])
                if replay:
                    sys.stdout.write(out)
                    sys.stdout.flush()
                    sys.stderr.write(err)
                    sys.stderr.flush()
                results[index[done[0]]] = kind, value
        finally:
            if started:  # stops a local instance; only disconnects from a cluster
                ray.shutdown()
        exits = [code for kind, code in results if kind == "exit"]
        if exits:
            raise SystemExit(next((c for c in exits if c not in (0, None)), exits[0]))
        return [ret for kind, ret in results]


def _plain(node) -> Dict[str, Any]:
    if node is None:
        return {}
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else dict(node)


def _main_module() -> tuple[str | None, str | None]:
    """How the driver was started (``python -m NAME`` or ``python FILE``), so that a worker
    can import it as multiprocessing's spawn does: what its top level registers (OmegaConf
    resolvers, plugins) is then there for the job too."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    return (spec.name if spec is not None else None), getattr(main, "__file__", None)


def _prepare(main: tuple[str | None, str | None], cwd: str) -> None:
    if os.path.isdir(cwd):
        os.chdir(cwd)
    name, path = main
    if name and name != "__main__":
        if name not in sys.modules:
            importlib.import_module(name)
    elif path and os.path.isfile(path) and "__mp_main__" not in sys.modules:
        sys.modules["__mp_main__"] = type(sys)("__mp_main__")
        sys.modules["__mp_main__"].__dict__.update(runpy.run_path(path, run_name="__mp_main__"))


class _Tee(io.TextIOBase):
    """A worker's stream that also keeps what the job writes, for the driver to print."""

    def __init__(self, stream, kept: io.StringIO) -> None:
        self.stream, self.kept = stream, kept

    def write(self, text: str) -> int:
        self.kept.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return False

    @property
    def encoding(self):
        return getattr(self.stream, "encoding", "utf-8")


def _lines(text: str) -> str:
    """What a terminal would show after the job, without progress bars: the last state of
    each line (text after its last carriage return), blank lines left out."""
    shown = [line.rsplit("\r", 1)[-1].rstrip() for line in text.split("\n")]
    return "".join(f"{line}\n" for line in shown if line.strip())


def _execute_job(shared, sweep_config: DictConfig):
    """One job in a Ray worker: ``(kind, value, stdout, stderr)`` with kind ``"return"`` and
    the JobReturn, or ``"exit"`` and the exit code if the job exited."""
    hydra_context, task_function, singleton_state, main, cwd = shared
    _prepare(main, cwd)
    setup_globals()
    Singleton.set_state(singleton_state)
    HydraConfig.instance().set_config(sweep_config)
    out, err = io.StringIO(), io.StringIO()
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Tee(sys.stdout, out), _Tee(sys.stderr, err)
    try:
        result = "return", run_job(hydra_context=hydra_context, task_function=task_function, config=sweep_config,
                                   job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
    except SystemExit as e:
        result = "exit", e.code
    finally:
        sys.stdout, sys.stderr = streams
        sys.stdout.flush()
        sys.stderr.flush()
    return (*result, _lines(out.getvalue()), _lines(err.getvalue()))
