"""The zoo: trained policies kept in the repository, one folder per task, method and seed.

    python -m agents.policies.zoo export runs/target_enclosing_ppo_shared_s3      # a finished run
    python -m agents.policies.zoo list                                           # what the zoo holds
    python -m agents.evaluation.benchmark --tasks target_enclosing \\
        --policies expert,zoo:target_enclosing/ppo_shared

Layout (``zoo/`` at the repository root, or ``$MRENVS_ZOO``)::

    zoo/<task>/<method>/seed_<k>/policy.pt            the actor's part of the policy's state_dict
                                                      (torch.save): no critic, no optimizer
    zoo/<task>/<method>/seed_<k>/policy.obs_norm.npz  observation statistics (plain arrays, no pickle):
                                                      SB3 VecNormalize's mean, var, clip, epsilon, or
                                                      an agents.training.marl run's loc and scale per agent
    zoo/<task>/<method>/seed_<k>/config.json          train.py's configuration, plus the checkpoint step,
                                                      the training wall-clock and its time segments
    zoo/<task>/<method>/seed_<k>/eval.csv             the run's evaluation curve (train.py's eval.csv)

``<method>`` is ``<algo>_<mode>`` (``ppo_shared``, ``ppo_residual``, ``recurrent_ppo_shared``; from
BenchMARL, :mod:`agents.training.marl`: ``mappo_shared``, ``ippo_shared``, ``masac_shared``, whose
``policy.pt`` is the actor's weights, rebuilt by :mod:`agents.policies.marl_policy`).
The exported weights are those of the run's ``best.zip`` (the best on the evaluation seeds
1000.., disjoint from the benchmark's), the checkpoint ``ppo:RUN`` loads. A zoo policy is
rebuilt as the SB3 policy class with the run's ``policy_kwargs`` and the spaces of its
training environment, then the saved state is loaded, so it acts exactly like the
checkpoint (``tests/test_zoo.py``). Acting needs only the actor, so the value function's
weights (:data:`CRITIC_PREFIXES`) are not kept: they are about half of a PPO policy and two
thirds of a SAC one. ``python -m agents.policies.zoo slim`` drops them from entries that
still hold them.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import re
import shutil
import sys
import zipfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
PREFIX = "zoo:"
SEED_DIR = re.compile(r"^seed_(\d+)$")
NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")  # one path segment: no '..', '/', '\\' or drive
#: the state_dict keys of the value function in SB3's policies, which acting never reads:
#: PPO's and RecurrentPPO's value network (and RecurrentPPO's critic LSTM or linear layer),
#: SAC's and TD3's critics and their targets
CRITIC_PREFIXES = ("mlp_extractor.value_net.", "value_net.", "critic.", "critic_target.", "lstm_critic.")


def actor_state(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` without the value function's entries (:data:`CRITIC_PREFIXES`)."""
    return {k: v for k, v in state.items() if not k.startswith(CRITIC_PREFIXES)}


def spec_parts(spec: str) -> list[str]:
    """The ``TASK/METHOD[/seed_K]`` segments of a zoo spec, each a plain name inside the zoo.

    Raises ``ValueError`` for an absolute path, ``..``, an empty segment or any other
    segment that is not a plain file name, so a spec never resolves outside the zoo.
    """
    body = spec[len(PREFIX):] if spec.startswith(PREFIX) else spec
    if body.startswith(("/", "\\")) or (len(body) > 1 and body[1] == ":"):
        raise ValueError(f"{spec!r}: a zoo spec names TASK/METHOD[/seed_K] inside the zoo, not an "
                         "absolute path")
    parts = body.rstrip("/").split("/")
    bad = [p for p in parts if not NAME.match(p) or set(p) <= {"."}]
    if bad:
        raise ValueError(f"{spec!r}: {bad[0]!r} is not a name inside the zoo (zoo specs are "
                         "zoo:TASK/METHOD[/seed_K]; '..', empty and absolute segments are refused)")
    return parts


def _inside(root: Path, *parts: str) -> Path:
    """``root/parts`` after checking that it stays inside ``root`` (symbolic links included)."""
    path = root.joinpath(*parts)
    if not path.resolve().is_relative_to(root.resolve()):
        raise ValueError(f"{'/'.join(parts)!r} resolves outside the zoo ({root})")
    return path


def zoo_root() -> Path:
    """The zoo folder: ``$MRENVS_ZOO`` if set, else ``zoo/`` at the repository root."""
    return Path(os.environ.get("MRENVS_ZOO", ROOT / "zoo"))


def method_name(cfg: dict[str, Any]) -> str:
    """A run's method label, ``<algo>_<mode>``."""
    return f"{cfg['algo']}_{cfg['mode']}"


def seed_folders(task: str, method: str, root: Path | None = None) -> list[Path]:
    """The seed folders of ``task``/``method``, in seed order (empty when none)."""
    folder = _inside(root or zoo_root(), task, method)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := SEED_DIR.match(p.name)) and p.is_dir()]
    return [p for _, p in sorted(found)]


def methods(task: str, root: Path | None = None) -> list[str]:
    """The methods the zoo holds for ``task`` (sorted)."""
    folder = _inside(root or zoo_root(), task)
    return sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []


def expand(spec: str, root: Path | None = None) -> list[str]:
    """``zoo:TASK/METHOD`` -> one ``zoo:TASK/METHOD/seed_K`` spec per seed; a seed spec or any
    other spec is returned as it is. Raises ``ValueError`` for a method the zoo lacks."""
    if not spec.startswith(PREFIX):
        return [spec]
    parts = spec_parts(spec)
    if len(parts) == 3:
        return [spec]
    if len(parts) != 2:
        raise ValueError(f"{spec!r}: expected zoo:TASK/METHOD or zoo:TASK/METHOD/seed_K")
    task, method = parts
    seeds = seed_folders(task, method, root)
    if not seeds:
        have = ", ".join(methods(task, root)) or "nothing"
        raise ValueError(f"{spec!r}: the zoo ({root or zoo_root()}) has no seeds of {task}/{method} "
                         f"(it has for {task}: {have})")
    return [f"{PREFIX}{task}/{method}/{p.name}" for p in seeds]


def method_of(policy: str) -> str:
    """The method a policy name belongs to: a zoo seed spec loses its ``/seed_K``."""
    if policy.startswith(PREFIX) and policy.count("/") == 2:
        return policy.rsplit("/", 1)[0]
    return policy


def folder_of(spec: str, root: Path | None = None) -> Path:
    """The seed folder of ``zoo:TASK/METHOD/seed_K``."""
    parts = spec_parts(spec)
    if len(parts) != 3 or not SEED_DIR.match(parts[2]):
        raise ValueError(f"{spec!r}: expected zoo:TASK/METHOD/seed_K")
    return _inside(root or zoo_root(), *parts)


def seed_destination(cfg: dict[str, Any], root: Path | None = None, suffix: str = "") -> Path:
    """The zoo folder a run's policy is exported to (its task, method and seed are checked to
    be plain names, so a run's config cannot point the export, which replaces the folder,
    outside the zoo)."""
    seed = cfg.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"the run's seed {seed!r} is not a non-negative integer")
    parts = spec_parts(f"{cfg['task']}/{method_name(cfg)}{suffix}/seed_{seed}")
    return _inside(root or zoo_root(), *parts)


def trained_action_repeat(spec: str) -> int | None:
    """The ``action_repeat`` a learned policy was trained with (its training env's; ``None`` where
    it set none or ``spec`` is not learned): a ``zoo:TASK/METHOD/seed_K`` entry's or a checkpoint
    spec's (``ppo:RUN``, ...). The benchmark and the stress suite step a learned policy's episodes
    at that control period (delayed_sync's and manipulator_consensus's from-scratch runs train at
    10 ms against the expert's 1 ms), on the same seeded starts."""
    if spec.startswith(PREFIX):
        env = read_config(folder_of(spec))["env"]
    elif ":" in spec and not spec.startswith("expert"):
        from .sb3_policy import read_run

        env = read_run(spec.partition(":")[2])[0]["env"]
    else:
        return None
    return env.get("action_repeat")


#: the flags whose value is a path on the training machine
PATH_FLAGS = ("--out", "--resume", "--config")
#: programs that have moved since older entries recorded their commands: the name a record
#: holds -> the module that runs it now
MOVED_MODULES = {"agents.marl": "agents.training.marl", "agents.zoo": "agents.policies.zoo",
                 "agents.benchmark": "agents.evaluation.benchmark"}


def portable_command(command: str) -> str:
    """``command`` as a user retypes it in a checkout: an absolute path to the program as
    ``python train.py`` (or the program's name), and an absolute path after
    ``--out``/``--resume``/``--config`` as ``runs/<its last part>``, so that a zoo record
    names no folder of the machine that trained it, and a module that has moved since the
    record was made (:data:`MOVED_MODULES`, after ``python -m``) by its current name. Words
    are split at spaces, as the record joined them; nothing else changes."""
    words = command.split(" ")
    if words and Path(words[0]).is_absolute():
        name = Path(words[0]).name
        words[:1] = ["python", "train.py"] if name == "train.py" else [name]
    if len(words) > 2 and words[1] == "-m":
        words[2] = MOVED_MODULES.get(words[2], words[2])
    for i, word in enumerate(words[:-1]):
        if word in PATH_FLAGS and Path(words[i + 1]).is_absolute():
            words[i + 1] = f"runs/{Path(words[i + 1]).name}"
    return " ".join(words)


def check_label(label: str) -> str:
    """``label`` (appended to a method's name, e.g. ``_2M`` for a matched-budget row) if it
    keeps the method one plain name; ``ValueError`` otherwise."""
    if label and not NAME.match(f"m{label}"):
        raise ValueError(f"label {label!r}: letters, digits, '_', '.' and '-' only")
    return label


def export_run(run: str | Path, root: Path | None = None,
               segments: list[tuple[float, float]] | None = None, final: bool = False,
               cpu_s: float | None = None, label: str = "") -> Path:
    """Copy a finished train.py run's selected policy into the zoo; returns the seed folder.

    The selected policy is the run's best checkpoint on the evaluation seeds; with ``final``
    its last one (``latest.zip``), under the method ``<algo>_<mode>_final``, so that tables
    can give both. ``cpu_s``: the CPU-seconds the run's processes used (recorded as given).
    ``label`` is appended to the method's name (``<algo>_<mode><label>[_final]``): the rows
    of one comparison at one budget keep their own names beside the others.

    ``segments`` are the (start, end) Unix times the run trained in (several for a run
    continued with ``--resume``); default one, from the run folder's ``config.json``
    (written at the start) to its ``latest.zip`` (written at the end). Their total is the
    training wall-clock; the learning curves count only time inside them.
    """
    import torch

    from .sb3_load import load_sb3
    from .sb3_policy import POLICY_NAMES, ObsNormalizer, algo_class, read_run

    run = Path(run)
    if _is_marl_run(run):
        if segments is not None or final:
            raise ValueError("an agents.training.marl run trains in one segment (it has no --resume) "
                             "and keeps its best actor: drop --segments and --final")
        return export_marl_run(run, root, cpu_s=cpu_s, label=label)
    cfg, ckpt = read_run(run)
    if final:
        ckpt = run / "checkpoints" / "latest.zip"
        if not ckpt.exists():
            raise FileNotFoundError(f"no checkpoint at {ckpt}")
    model = load_sb3(algo_class(cfg["algo"]), POLICY_NAMES[cfg["algo"]], ckpt, cfg, device="cpu")
    dest = seed_destination(cfg, root, suffix=check_label(label) + ("_final" if final else ""))
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    state = actor_state({k: v.detach().clone() for k, v in model.policy.state_dict().items()})
    torch.save(state, dest / "policy.pt")
    norm = ObsNormalizer.load(ckpt)
    if norm is not None:
        norm.save(dest / "policy.pt")
    latest = run / "checkpoints" / "latest.zip"
    if segments is None:
        end = latest.stat().st_mtime if latest.exists() else float("nan")
        segments = [((run / "config.json").stat().st_mtime, end)]
    started = segments[0][0]
    wall_s = sum(b - a for a, b in segments)
    best = run / "checkpoints" / "best.json"
    if isinstance(cfg.get("command"), str):
        cfg = {**cfg, "command": portable_command(cfg["command"])}
    record = {**cfg, "zoo": {"checkpoint": ckpt.name, "checkpoint_step": int(model.num_timesteps),
                             "best_on_eval_seeds": json.loads(best.read_text()) if best.exists() else None,
                             "trained_timesteps": trained_steps(run), "wall_s": round(float(wall_s), 1),
                             "started_unix": round(started, 1),
                             "cpu_s": None if cpu_s is None else round(float(cpu_s), 1),
                             "segments": [[round(a, 1), round(b, 1)] for a, b in segments], "run": run.name}}
    (dest / "config.json").write_text(json.dumps(record, indent=2))
    if (run / "eval.csv").exists():
        shutil.copy(run / "eval.csv", dest / "eval.csv")
    return dest


def _is_marl_run(run: Path) -> bool:
    """Whether ``run`` is an ``agents.training.marl`` (BenchMARL) run folder."""
    path = run / "config.json"
    return path.is_file() and json.loads(path.read_text()).get("backend") == "benchmarl"


def export_marl_run(run: str | Path, root: Path | None = None, cpu_s: float | None = None,
                    label: str = "") -> Path:
    """Copy a finished ``agents.training.marl`` run's best actor into the zoo (method ``<algo>_shared``;
    its last actor where no evaluation had a finite main metric); returns the seed folder. The
    run trained in one segment, from its start to its end (``checkpoints/latest.json``); its
    steps are agent-steps (see :mod:`agents.training.marl`)."""
    run = Path(run)
    cfg = json.loads((run / "config.json").read_text())
    ckpt, done = run / "checkpoints" / "best.pt", run / "checkpoints" / "latest.json"
    if not done.exists():
        raise FileNotFoundError(f"no {done} (the run has not finished)")
    end = json.loads(done.read_text())
    best = None
    if ckpt.exists():
        best = json.loads(ckpt.with_suffix(".json").read_text())
    elif end.get("stopped_by") == "diverged":
        raise FileNotFoundError(f"no {ckpt} (the run diverged at {end['diverged_at_frames']} frames, "
                                "before its first evaluation with finite metrics)")
    else:
        # no evaluation had a finite main metric (train.py's rule keeps no best then): the last
        # actor, as train.py's runs fall back to latest.zip, so that the seed is not dropped
        ckpt = done.with_suffix(".pt")
    dest = seed_destination(cfg, root, suffix=check_label(label))
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    shutil.copyfile(ckpt, dest / "policy.pt")  # the actor's weights only (agents.policies.marl_policy)
    from .marl_policy import MarlObsNorm

    norm = MarlObsNorm.load(ckpt)  # read and checked, not copied blind
    if norm is not None:
        norm.save(dest / "policy.pt")
    elif cfg.get("normalization", {}).get("observations"):
        raise FileNotFoundError(f"no {MarlObsNorm.path_for(ckpt)} (the run normalised its observations)")
    segments = [[end["started_unix"], end["ended_unix"]]]
    kept = best or end
    if isinstance(cfg.get("command"), str):
        cfg = {**cfg, "command": portable_command(cfg["command"])}
    record = {**cfg, "zoo": {"checkpoint": ckpt.name, "checkpoint_step": int(kept["timesteps"]),
                             "checkpoint_frames": int(kept["frames"]), "best_on_eval_seeds": best,
                             "trained_timesteps": int(end["timesteps"]), "trained_frames": int(end["frames"]),
                             "stopped_by": end["stopped_by"],
                             "diverged_at_frames": end.get("diverged_at_frames"), "wall_s": end["wall_s"],
                             "started_unix": end["started_unix"], "segments": segments,
                             "cpu_s": None if cpu_s is None else round(float(cpu_s), 1), "run": run.name}}
    (dest / "config.json").write_text(json.dumps(record, indent=2))
    if (run / "eval.csv").exists():
        shutil.copy(run / "eval.csv", dest / "eval.csv")
    return dest


def trained_steps(run: Path) -> int | None:
    """The step count of the run's last checkpoint (``latest.zip``; None without one)."""
    from .checkpoints import UntrustedState, read_state, saved_timesteps

    latest = run / "checkpoints" / "latest.zip"
    if not latest.exists():
        return None
    try:
        state = read_state(latest)
    except UntrustedState:  # an older run's pickled state is not read: SB3's count instead
        return saved_timesteps(latest)
    return None if state is None else int(state["num_timesteps"])


def read_config(folder: Path) -> dict[str, Any]:
    """A seed folder's ``config.json``; ``FileNotFoundError`` naming the folder when absent."""
    path = folder / "config.json"
    if not path.exists():
        raise FileNotFoundError(f"{folder} is not a zoo seed folder (no config.json)")
    return json.loads(path.read_text())


def build_policy(cfg: dict[str, Any], state: dict[str, Any]) -> Any:
    """The SB3 policy object of a zoo entry, with its saved parameters, in evaluation mode.

    ``state`` holds every actor parameter of the policy; the value function's (which acting
    never reads) may be absent and are then left at their initial values. ``ValueError``
    names the keys when an actor parameter is missing or a key is not the policy's."""
    from mrenvs.sb3 import BatchedVecEnv

    from .sb3_policy import POLICY_NAMES, algo_class

    # the training env's spaces (as train.make_vec_env builds it, one env)
    venv = BatchedVecEnv(cfg["task"], 1, mode="shared" if cfg["mode"] == "residual" else cfg["mode"],
                         residual=cfg["residual"], residual_scale=cfg["residual_scale"] or 0.3, **cfg["env"])
    cls = algo_class(cfg["algo"]).policy_aliases[POLICY_NAMES[cfg["algo"]]]
    kwargs = dict(cfg["algo_kwargs"].get("policy_kwargs", {}))
    policy = cls(venv.observation_space, venv.action_space, lambda _: 0.0, **kwargs)
    result = policy.load_state_dict(state, strict=False)
    missing = [k for k in result.missing_keys if not k.startswith(CRITIC_PREFIXES)]
    if missing or result.unexpected_keys:
        raise ValueError(f"the saved weights do not fit the {cfg['algo']} policy of this entry: "
                         f"missing {missing}, unexpected {list(result.unexpected_keys)}")
    policy.set_training_mode(False)
    return policy


def load_zoo_policy(spec: str, public: Any, num_envs: int, root: Path | None = None) -> Any:
    """``zoo:TASK/METHOD/seed_K`` -> a batched policy for ``public.task`` (see
    :class:`agents.policies.sb3_policy.LearnedBatchPolicy`)."""
    import torch

    from .sb3_policy import LearnedBatchPolicy, ObsNormalizer

    folder = folder_of(spec, root)
    cfg = read_config(folder)
    if cfg["task"] != public.task:
        raise ValueError(f"{spec} was trained on {cfg['task']}, not {public.task}")
    if cfg.get("backend") == "benchmarl":  # a BenchMARL actor, rebuilt in plain torch
        from .marl_policy import load_policy

        marl = load_policy(folder, cfg, public, num_envs, name=spec)
        marl.source = f"{folder}, step {cfg['zoo']['checkpoint_step']}"
        return marl
    policy = build_policy(cfg, torch.load(folder / "policy.pt", map_location="cpu", weights_only=True))
    scale = cfg["residual_scale"] if cfg["residual"] else None
    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]
    out = LearnedBatchPolicy(policy, mode, public, num_envs, scale, name=spec,
                             trained_act_high=cfg.get("act_high"),
                             obs_norm=ObsNormalizer.load(folder / "policy.pt"))
    out.source = f"{folder}, step {cfg['zoo']['checkpoint_step']}"
    return out


def slim(root: Path | None = None) -> int:
    """Rewrite every SB3 entry's ``policy.pt`` under ``root`` without the value function's
    weights (:func:`actor_state`); returns how many changed. The actor's tensors are kept as
    they are, so the entries act exactly as before. BenchMARL entries (an actor already) are
    left alone."""
    import torch

    from .checkpoints import atomic_path

    changed = 0
    for path in sorted((root or zoo_root()).rglob("policy.pt")):
        if read_config(path.parent).get("backend") == "benchmarl":
            continue
        state = torch.load(path, map_location="cpu", weights_only=True)
        kept = actor_state(state)
        if len(kept) < len(state):
            with atomic_path(path) as tmp:
                torch.save(kept, tmp)
            changed += 1
    return changed


def size_bytes(root: Path | None = None) -> int:
    """Total size of the zoo's files."""
    base = root or zoo_root()
    return sum(p.stat().st_size for p in base.rglob("*") if p.is_file()) if base.exists() else 0


def main(argv: list[str] | None = None) -> None:
    """``export RUN ...`` (copy finished runs into the zoo) or ``list`` (seeds per method)."""
    p = argparse.ArgumentParser(prog="python -m agents.policies.zoo", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("export", help="copy finished train.py or agents.training.marl runs into the zoo")
    ex.add_argument("runs", nargs="+", help="train.py or python -m agents.training.marl run folders")
    ex.add_argument("--segments", default=None, metavar="START:END,...",
                    help="Unix times the run trained in, for a run continued with --resume (default: "
                         "config.json's to latest.zip's modification time)")
    ex.add_argument("--cpu-seconds", type=float, default=None, metavar="S",
                    help="CPU-seconds the run's training processes used, recorded with it")
    ex.add_argument("--final", action="store_true",
                    help="export the run's last checkpoint (method <algo>_<mode>_final) instead of its "
                         "best on the evaluation seeds")
    ex.add_argument("--label", default="", metavar="SUFFIX",
                    help="appended to the method's name, e.g. _2M for the rows of a matched budget")
    sub.add_parser("list", help="seeds per task and method, and the zoo's size")
    sl = sub.add_parser("slim", help="drop the value function's weights from entries that still hold them")
    sl.add_argument("root", nargs="?", default=None, help="the zoo folder (default: the zoo)")
    args = p.parse_args(argv)
    if args.command == "export":
        for run in args.runs:
            try:
                segments = None if args.segments is None else [
                    tuple(float(x) for x in seg.split(":")) for seg in args.segments.split(",")]
                dest = export_run(run, segments=segments, final=args.final, cpu_s=args.cpu_seconds,
                                  label=args.label)
                print(f"{run} -> {dest}")
            except (FileNotFoundError, KeyError, ValueError, zipfile.BadZipFile,
                    pickle.UnpicklingError) as exc:
                print(f"python -m agents.policies.zoo: error: {run}: {exc}", file=sys.stderr)
                raise SystemExit(2) from None
        return
    if args.command == "slim":
        root = Path(args.root) if args.root else zoo_root()
        before = size_bytes(root)
        changed = slim(root)
        print(f"{changed} policies slimmed: {before / 1e6:.2f} -> {size_bytes(root) / 1e6:.2f} MB in {root}")
        return
    import mrenvs

    for task in mrenvs.TASKS:
        for method in methods(task):
            print(f"{task}/{method}: {len(seed_folders(task, method))} seeds")
    print(f"size: {size_bytes() / 1e6:.2f} MB in {zoo_root()}")


if __name__ == "__main__":
    main()
